"""What every command of the command line shares: the one error exit.

A user error (a bad study file, a missing results folder, a wrong option) is
one line on stderr, ``error: <file>: <key>: <message>``, and exit status 2;
never a traceback.
"""

import typer

__all__ = ["fail"]


def fail(message: str, code: int = 2) -> None:
    """Print ``error: message`` on stderr and exit with ``code``.

    Parameters
    ----------
    message : str
        One line, e.g. the text of a :class:`railopt.studyfile.StudyError`.
    code : int
        Exit status: 2 for bad input (default), 1 for a comparison outside its tolerance.

    Raises
    ------
    typer.Exit
        Always.
    """
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)
