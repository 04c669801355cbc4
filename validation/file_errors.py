"""The error of a file the user wrote (campaign, name map): every problem at once, each located."""
from __future__ import annotations


class ProblemsError(ValueError):
    """A file cannot be used; :attr:`problems` lists every problem found, each with its location.

    Parameters
    ----------
    subject : str
        What could not be used, e.g. ``"name map maps/om.toml"``.
    problems : list of str
        One line per problem.
    """

    def __init__(self, subject: str, problems: list[str]):
        self.problems = list(problems)
        super().__init__(f"{subject}: {len(self.problems)} problem(s):\n"
                         + "\n".join(f"  - {problem}" for problem in self.problems))
