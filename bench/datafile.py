"""Reading a user's measured response: CSV or ``.npy``, one column per channel.

Every problem with a file is a :class:`DataError` whose ``str()`` names the file, the place
(row and column, 1-based as a spreadsheet shows them) and the value.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import UserError
from .files import ReadError, read_bounded

#: Largest data file read (a 10^7-sample, 8-channel text record is about 1.5 GiB).
DATA_LIMIT = 2 * 2**30


class DataError(UserError, ValueError):
    """A data file cannot be used; ``str()`` is the one-line user message."""


@dataclass(frozen=True)
class Record:
    """A sampled response: ``samples`` (N, channels), the interval ``dt`` (s), channel names."""

    samples: np.ndarray
    dt: float
    channels: tuple[str, ...]


def _parse_csv(path: Path, delimiter: str) -> tuple[list[str] | None, np.ndarray]:
    try:
        text = read_bounded(path, DATA_LIMIT).decode("utf-8-sig")
    except ReadError as exc:
        raise DataError(f"{path}: {exc.reason}") from None
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: is not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    rows = [r for r in csv.reader(io.StringIO(text), delimiter=delimiter) if any(c.strip() for c in r)]
    if not rows:
        raise DataError(f"{path}: no data")
    header = None

    def numeric(cell: str) -> bool:
        try:
            float(cell)
            return True
        except ValueError:
            return False

    if not all(numeric(c) for c in rows[0]):
        header, rows = [c.strip() for c in rows[0]], rows[1:]
    if not rows:
        raise DataError(f"{path}: a header but no data rows")
    width = len(rows[0])
    if width == 1 and any(d in text for d in (";", "\t", ",") if d != delimiter):
        other = next(d for d in (";", "\t", ",") if d != delimiter and d in text)
        raise DataError(f"{path}: every row is one field with delimiter {delimiter!r}, but the "
                        f"file contains {other!r}: pass --delimiter {other!r}")
    data = np.empty((len(rows), width))
    first = 2 if header else 1
    for i, row in enumerate(rows):
        if len(row) != width:
            raise DataError(f"{path}: row {i + first} has {len(row)} fields, expected {width} "
                            f"(delimiter {delimiter!r})")
        for j, cell in enumerate(row):
            try:
                data[i, j] = float(cell)
            except ValueError:
                raise DataError(f"{path}: row {i + first}, column {j + 1}: {cell.strip()!r} is not "
                                "a number") from None
    return header, data


def read_record(path: str | Path, *, dt: float | None = None, time_column: int | None = None,
                delimiter: str = ",") -> Record:
    """Read a response file.

    Parameters
    ----------
    path : str or Path
        ``.npy`` (shape (N,) or (N, channels)) or delimited text (an optional header row).
    dt : float, optional
        Sampling interval (s). Required unless a time column gives it.
    time_column : int, optional
        1-based column holding time (s); it must be uniformly spaced (to 1e-6 relative) and,
        with ``dt``, agree with it.
    delimiter : str
        Field separator of a text file.

    Raises
    ------
    DataError
        For an unreadable or malformed file, non-numeric, NaN or infinite values, a bad time
        column, or a missing ``dt``.
    """
    path = Path(path)
    if path.suffix == ".npy":
        try:
            data = np.load(io.BytesIO(read_bounded(path, DATA_LIMIT)), allow_pickle=False)
        except ReadError as exc:
            raise DataError(f"{path}: {exc.reason}") from None
        except (OSError, ValueError, EOFError) as exc:
            raise DataError(f"{path}: not a readable .npy array ({exc})") from None
        if data.dtype.kind not in "iuf" or data.ndim not in (1, 2):
            raise DataError(f"{path}: needs a real array of shape (N,) or (N, channels), "
                            f"got {data.dtype} {data.shape}")
        data = np.asarray(data, dtype=float).reshape(len(data), -1)
        header = None
    else:
        header, data = _parse_csv(path, delimiter)
    bad = ~np.isfinite(data)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise DataError(f"{path}: row {i + 1 + (header is not None)}, column {j + 1}: "
                        f"{data[i, j]!r} (NaN or infinity is not a sample)")
    names = header or [f"ch{j + 1}" for j in range(data.shape[1])]
    if time_column is not None:
        if not 1 <= time_column <= data.shape[1]:
            raise DataError(f"--time-column {time_column}: the file has {data.shape[1]} columns")
        t = data[:, time_column - 1]
        steps = np.diff(t)
        if len(t) < 2 or steps.min() <= 0 or np.ptp(steps) > 1e-6 * abs(steps.mean()):
            raise DataError(f"{path}: time column {time_column} is not uniformly increasing")
        dt_file = float(steps.mean())
        if dt is not None and abs(dt - dt_file) > 1e-6 * dt_file:
            raise DataError(f"--dt {dt:g} disagrees with the time column (step {dt_file:g} s)")
        dt = dt_file
        keep = [j for j in range(data.shape[1]) if j != time_column - 1]
        data, names = data[:, keep], [names[j] for j in keep]
    if dt is None:
        raise DataError("--dt is required (or --time-column to read it from the file)")
    if not (np.isfinite(dt) and dt > 0):
        raise DataError(f"--dt {dt!r}: must be a finite number > 0 (seconds)")
    if data.shape[1] == 0:
        raise DataError(f"{path}: no response channel besides the time column")
    return Record(samples=data, dt=float(dt), channels=tuple(names))
