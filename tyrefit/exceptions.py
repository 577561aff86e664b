"""Exceptions and warnings raised by tyrefit.

Exception policy
----------------
* Anything the *user* can fix (a missing file, a wrong unit, a missing channel,
  a parameter file of the wrong schema, ...) raises a subclass of
  :class:`TyrefitError`.  Its message says what is wrong, where, and how to fix
  it, in one or two lines.  The CLI prints the message and exits with code 2.
* A fit that runs but does not converge raises :class:`FitError` (exit code 1
  from the CLI) unless the caller asked to keep unconverged results.
* Data quality problems that do not make the result wrong (short gaps that were
  interpolated, rows with Fz <= 0, a corner with a dead sensor that is left out,
  a truncated MCAP file that was salvaged) are *warnings*: they are issued as
  :class:`TelemetryWarning` and also collected in ``Telemetry.meta.warnings`` so
  that reports and the CLI can show them.
* Programming errors (wrong types passed to the API) raise the usual built-in
  ``TypeError``/``ValueError``.
"""

from __future__ import annotations


class TyrefitError(Exception):
    """Base class of all errors a user can act on."""


class TelemetryError(TyrefitError):
    """A telemetry file cannot be read or does not make sense."""


class FileFormatError(TelemetryError):
    """The file is not a readable MCAP/CSV file (or is empty, or cannot be decoded)."""


class ChannelMissingError(TelemetryError):
    """A required channel is not in the file."""


class UnitError(TelemetryError):
    """A unit is unknown, cannot be converted, or is declared wrongly."""


class TimestampError(TelemetryError):
    """Timestamps are not monotonic or are duplicated."""


class ChannelMapError(TyrefitError):
    """A channel map file is malformed."""


class ModelError(TyrefitError):
    """A model definition is inconsistent (unknown parameter, duplicate term, ...)."""


class ParamsFileError(TyrefitError):
    """A parameter YAML file has the wrong schema, a missing key or an unknown unit."""


class CarFileError(TyrefitError):
    """A car description (YAML) has the wrong schema, a missing key, an unknown unit or a value out of range."""


class FitSetupError(TyrefitError):
    """A fit was asked for wrongly (unknown parameter or corner, too few readings)."""


class OutputError(TyrefitError):
    """An output cannot be written (missing folder, read-only, a folder where a file is meant), or
    would overwrite one of the command's inputs."""


class UntrustedCodeError(ParamsFileError):
    """A parameter file names a user term (Python code) that was not trusted, or whose file changed."""


class MissingExtraError(TyrefitError):
    """A command needs an optional extra (``pip install 'tyrefit[NAME]'``) that is not installed."""


class LiveError(TyrefitError):
    """The live estimator cannot start: a model that cannot run on the stream, a port in use, a bad source."""


class FitError(TyrefitError):
    """A fit ran but did not converge (exit code 1 from the CLI)."""


class ExportError(TyrefitError):
    """The fitted model cannot be exported as asked (a missing tool, a corner the file lacks, ...)."""


class TyrefitWarning(UserWarning):
    """Base class of tyrefit warnings."""


class TelemetryWarning(TyrefitWarning):
    """A data-quality issue that was handled (interpolated, flagged, salvaged)."""


class FitWarning(TyrefitWarning):
    """A fit result that needs care (parameter at a bound, poor conditioning)."""
