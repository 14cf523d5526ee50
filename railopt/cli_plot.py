"""Commands registered on the railopt CLI by this module (placeholder until implemented)."""


def register(app) -> None:
    """Add this module's commands to the typer app."""
