"""The exceptions of rbs. Every message is one line, as the `rbs` command prints it."""


class InputError(ValueError):
    """Bad input: an unknown task, a bad config key, an unreadable file, a database the store
    refuses, a rule verdict that cannot be committed. Nothing was changed."""


class RuleError(InputError):
    """A rule text that does not parse or check.

    str(e) is the first diagnostic as `rbs rule check` prints it,
    "FILE:LINE:COL: error: MESSAGE"; `file`, `line`, `column` (1-based) and `message` are
    its parts, and `diagnostics` lists every problem as (file, line, column, message).
    """

    def __init__(self, text, file, line, column, message, diagnostics):
        super().__init__(text)
        self.file = file
        self.line = line
        self.column = column
        self.message = message
        self.diagnostics = list(diagnostics)


class ObservationError(InputError):
    """An observation of the wrong shape, or one the shield refuses (a feature not finite or
    outside its schema range), e.g. "row 3: feature 'vehicles.2.x' is nan, outside its range
    [-200, 200]"."""
