"""The one exception of scenario input: bad input named in one line."""

from __future__ import annotations


class ScenarioError(ValueError):
    """Bad scenario input. ``str(err)`` is one line naming the file and/or ``[section] key``.

    Attributes:
        source: The file path (or ``"<default>"``, ``"<dict>"``) the input came from.
        detail: The message without the ``source:`` prefix.
    """

    def __init__(self, source: str, detail: str):
        self.source = str(source)
        self.detail = " ".join(str(detail).split())  # one line, whatever the cause said
        super().__init__(f"{self.source}: {self.detail}")
