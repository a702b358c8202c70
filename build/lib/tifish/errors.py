"""Errors a user can act on: one line naming the file, the path inside it and the problem."""
from __future__ import annotations


class InputError(Exception):
    """Bad input. ``str(err)`` is the one line shown to the user; the CLI exits with status 2.

    Parameters
    ----------
    file: the file on disk (or the option) that is wrong.
    where: the path inside the file (an HDF5 path such as ``/head/rotation``), or "" if none.
    problem: what is wrong, in words.
    """

    def __init__(self, file: str, where: str, problem: str):
        self.file = str(file)
        self.where = where
        self.problem = problem
        super().__init__(self.line())

    def line(self) -> str:
        if self.where:
            return f"{self.file}: {self.where}: {self.problem}"
        return f"{self.file}: {self.problem}"
