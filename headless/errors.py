"""The one way a harness command says no."""


class Refused(Exception):
    """Input the harness will not process; ``str()`` is the one-line reason (exit code 2).

    ``report`` holds whatever was measured before refusing; it still goes to ``--report``.
    """

    def __init__(self, reason, report=None):
        super().__init__(reason)
        self.report = report or {}
