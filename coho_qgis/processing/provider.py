"""The "COHO" Processing provider."""

from __future__ import annotations

import os

from qgis.core import QgsProcessingProvider
from qgis.PyQt.QtGui import QIcon

from .build_city_graph import BuildCityGraph
from .complete_layout import CompleteLayout
from .evaluate_layout import EvaluateLayout
from .fill_heights import FillMissingHeights
from .generate_layout import GenerateLayout
from .generate_with_style import GenerateWithStyle
from .learn_city import LearnFromCity
from .regenerate_area import RegenerateArea
from .socio_probe import SocioProbe

#: the plugin's icon (also metadata.txt's ``icon``, the dock's and its toolbar button's)
ICON = os.path.join(os.path.dirname(os.path.dirname(__file__)), "resources", "icon.svg")


class CohoProvider(QgsProcessingProvider):
    def loadAlgorithms(self) -> None:  # noqa: N802
        for algorithm in (BuildCityGraph(), FillMissingHeights(), CompleteLayout(), GenerateLayout(),
                          GenerateWithStyle(), RegenerateArea(), LearnFromCity(), EvaluateLayout(),
                          SocioProbe()):
            self.addAlgorithm(algorithm)

    def id(self) -> str:
        return "coho"

    def name(self) -> str:
        return "COHO"

    def longName(self) -> str:  # noqa: N802
        return "COHO city layouts"

    def icon(self) -> QIcon:
        return QIcon(ICON) if os.path.exists(ICON) else super().icon()
