"""The one error type the engine raises for bad user input."""


class InputError(ValueError):
    """Input that cannot be processed; the message names the problem for the user."""
