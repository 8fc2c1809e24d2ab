#!/bin/sh
# A real QGIS window under Xvfb with the plugin installed from its zip into a fresh profile; the dock
# completes the demo city and scripts/qgis_window.py saves docs/img/qgis_window.png and docs/img/map_3d.png.
# Usage: sh scripts/qgis_window.sh   (after make package; make screenshots runs it)
#        COHO_SHOT_TOOL=regenerate sh scripts/qgis_window.sh   (a redesign: docs/img/redesign_*.png)
set -eu
ROOT=$(cd "$(dirname "$0")/.." && pwd)
ZIP=$(ls "$ROOT"/dist/coho_qgis-*.zip | tail -n 1)
PROFILES=$(mktemp -d)
trap 'rm -rf "$PROFILES"' EXIT
mkdir -p "$PROFILES/profiles/default/python/plugins" "$PROFILES/profiles/default/QGIS"
unzip -q "$ZIP" -d "$PROFILES/profiles/default/python/plugins"
printf '[PythonPlugins]\ncoho_qgis=true\n[migration]\nsettings=true\nfileVersion=3\n' \
    > "$PROFILES/profiles/default/QGIS/QGIS3.ini"
export COHO_DEMO_PBF="$ROOT/.cache/demo/Helsinki.osm.pbf" COHO_SHOT_DIR="$ROOT/docs/img"
export COHO_SHOT_STATUS="$PROFILES/status.txt"
: > "$COHO_SHOT_STATUS"
env -u QT_QPA_PLATFORM timeout 300 xvfb-run -a -s "-screen 0 1600x1000x24 +extension GLX" \
    qgis --profiles-path "$PROFILES" --nologo --noversioncheck --code "$ROOT/scripts/qgis_window.py" \
    >"$PROFILES/qgis.log" 2>&1 || echo "qgis exited with status $?" >>"$COHO_SHOT_STATUS"
cp "$PROFILES/qgis.log" "${TMPDIR:-/tmp}/coho_qgis_window.log"
cat "$COHO_SHOT_STATUS"
if grep -q '^error' "$COHO_SHOT_STATUS" || ! grep -q '_3d.png' "$COHO_SHOT_STATUS"; then
    tail -n 30 "$PROFILES/qgis.log"
    exit 1
fi
