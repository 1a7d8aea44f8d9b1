"""The view's file writer: PNGs and pages written atomically and readable by everyone (0644).

:func:`write_readable` writes bytes to a temporary file beside the target and renames it
(``os.replace``) when complete, so a reader never sees a half-written figure or report, and a
failed write leaves the earlier file in place. :func:`write_png` renders a matplotlib figure
(Agg, no display) and writes it the same way. The figures (:mod:`.figures`) and the well report
(:mod:`.report`) both write through these.
"""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path
from typing import Any

FILE_MODE = 0o644  # mkstemp makes 0600; figures and reports are for reading


def write_readable(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically with mode :data:`FILE_MODE`."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_png(fig: Any, path: Path, dpi: int) -> None:
    """Render the matplotlib ``fig`` with Agg at ``dpi`` and write it to ``path`` atomically."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    write_readable(path, buf.getvalue())
