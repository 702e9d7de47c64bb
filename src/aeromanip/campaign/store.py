"""The campaign folder: the resolved spec, one table file per finished chunk, the merged table.

::

    DIR/campaign.json        resolved spec, version, source hash, table format, column kinds
    DIR/spec.toml            the campaign file as given (for the record)
    DIR/chunks/NAME.parquet  one per finished chunk (or .csv without pyarrow), NAME = controller-index
    DIR/chunks/NAME.h5       its trajectories, when the spec keeps them (written before the table)
    DIR/runs.parquet         every run, once all chunks are done
    DIR/report/              written by ``aeromanip campaign report``
    DIR/.lock                held (flock) by the process running the campaign: one at a time

Every file is written under a temporary name, flushed to disk and renamed into place, so a chunk
is either there whole or not at all: a process killed at any moment (``kill -9`` included) leaves
finished chunks intact and at most a ``.tmp-`` file, which ``resume`` removes. A chunk's table
file is the mark that it is done, so it is never run twice.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from aeromanip import __version__
from aeromanip._jit import source_hash
from aeromanip.campaign.engine import ChunkResult, column_kinds
from aeromanip.campaign.spec import CampaignSpec, spec_from_stored, spec_to_document
from aeromanip.config.loader import ConfigError

MARKER = "campaign.json"
CHUNKS = "chunks"
TMP_PREFIX = ".tmp-"
LOCK = ".lock"


def _ext(fmt: str) -> str:
    return ".parquet" if fmt == "parquet" else ".csv"


def _write_atomic(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=TMP_PREFIX + path.name + ".", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# ---------------------------------------------------------------- tables


def table_bytes(columns: dict[str, np.ndarray], kinds: dict[str, str], fmt: str) -> bytes:
    """A table as Parquet or CSV bytes (columns in ``kinds`` order)."""
    names = list(kinds)
    if fmt == "parquet":
        pa, pq = _pyarrow()

        types = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "str": pa.string()}
        arrays = [pa.array(list(columns[k]) if kinds[k] == "str" else columns[k], type=types[kinds[k]])
                  for k in names]
        buf = io.BytesIO()
        pq.write_table(pa.table(arrays, names=names), buf)
        return buf.getvalue()
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(names)
    n = len(columns[names[0]]) if names else 0
    for i in range(n):
        w.writerow([_csv_cell(columns[k][i], kinds[k]) for k in names])
    return out.getvalue().encode("utf-8")


def _pyarrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ConfigError("this campaign keeps its tables in Parquet, which needs pyarrow "
                          "(pip install pyarrow, or pip install 'aeromanip[dask]')") from None
    return pa, pq


def _csv_cell(v, kind: str) -> str:
    if kind == "float":
        return repr(float(v))  # repr round-trips a double exactly
    if kind == "bool":
        return "true" if v else "false"
    return str(v)


def read_table_file(path: Path, kinds: dict[str, str]) -> dict[str, np.ndarray]:
    if path.suffix == ".parquet":
        _, pq = _pyarrow()

        t = pq.read_table(path)
        out = {}
        for k in kinds:
            col = t.column(k).to_numpy(zero_copy_only=False)
            out[k] = _typed(col, kinds[k])
        return out
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    idx = {k: header.index(k) for k in kinds}
    out = {}
    for k, kind in kinds.items():
        raw = [r[idx[k]] for r in body]
        if kind == "float":
            out[k] = np.array([float(x) for x in raw], dtype=float)
        elif kind == "int":
            out[k] = np.array([int(x) for x in raw], dtype=np.int64)
        elif kind == "bool":
            out[k] = np.array([x == "true" for x in raw], dtype=bool)
        else:
            out[k] = _typed(np.array(raw, dtype=object), "str")
    return out


def _typed(col: np.ndarray, kind: str) -> np.ndarray:
    if kind == "str":
        a = np.empty(len(col), dtype=object)
        a[:] = list(col)
        return a
    return np.asarray(col, dtype={"int": np.int64, "float": float, "bool": bool}[kind])


def concat(tables: list[dict[str, np.ndarray]], kinds: dict[str, str]) -> dict[str, np.ndarray]:
    if not tables:
        return {k: _typed(np.array([], dtype=object), v) if v == "str" else np.array([], dtype=_np_dtype(v))
                for k, v in kinds.items()}
    return {k: np.concatenate([t[k] for t in tables]) for k in kinds}


def _np_dtype(kind: str):
    return {"int": np.int64, "float": float, "bool": bool, "str": object}[kind]


# ---------------------------------------------------------------- the folder


class Campaign:
    """An open campaign folder."""

    def __init__(self, folder: Path, spec: CampaignSpec, meta: dict) -> None:
        self.folder = Path(folder)
        self.spec = spec
        self.meta = meta
        self.kinds = column_kinds(spec)

    @property
    def chunk_dir(self) -> Path:
        return self.folder / CHUNKS

    def chunk_path(self, name: str) -> Path:
        return self.chunk_dir / (name + _ext(self.spec.table_format))

    def done(self) -> set[str]:
        """Names of the finished chunks."""
        ext = _ext(self.spec.table_format)
        return {p.name[: -len(ext)] for p in self.chunk_dir.glob("*" + ext) if not p.name.startswith(TMP_PREFIX)}

    def pending(self):
        done = self.done()
        return [c for c in self.spec.chunks() if c.name not in done]

    def lock(self) -> None:
        """Take the folder for this process (an advisory lock the OS drops when the process ends,
        however it ends), or refuse if another process is running the campaign."""
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock, the user keeps one process per folder
            return
        fd = os.open(self.folder / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise ConfigError(f"campaign '{self.folder}': another process is running it now; "
                              "wait for it or stop it, then resume") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._lock_fd = fd

    def remove_partial(self) -> int:
        """Delete what a killed process left half-written; returns how many files."""
        n = 0
        for p in self.chunk_dir.glob(TMP_PREFIX + "*"):
            p.unlink(missing_ok=True)
            n += 1
        for p in self.folder.glob(TMP_PREFIX + "*"):
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
            n += 1
        return n

    def write_chunk(self, res: ChunkResult) -> None:
        if res.trajectories is not None:
            self._write_trajectories(res)
        _write_atomic(self.chunk_path(res.chunk.name), table_bytes(res.columns, self.kinds, self.spec.table_format))

    def _write_trajectories(self, res: ChunkResult) -> None:
        import h5py

        path = self.chunk_dir / (res.chunk.name + ".h5")
        fd, tmp = tempfile.mkstemp(prefix=TMP_PREFIX + path.name + ".", dir=self.chunk_dir)
        os.close(fd)
        try:
            with h5py.File(tmp, "w") as f:
                f.create_dataset("log", data=res.trajectories, compression="gzip", compression_opts=4)
                f["run"] = res.columns["run"]
                f.attrs["controller"] = res.chunk.controller
                f.attrs["dt"] = res.dt_log
                f.attrs["columns"] = json.dumps({k: [s.start, s.stop] for k, s in res.trajectory_columns.items()})
                f.attrs["description"] = ("log[run, sample, column]: t, state x, then the log channels "
                                          "(sim.loop.LOG_CHANNELS); NaN after a divergence and for invalid runs")
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def read_runs(self) -> dict[str, np.ndarray]:
        """Every finished run, controller by controller in run order."""
        order = {c.name: i for i, c in enumerate(self.spec.chunks())}
        names = sorted(self.done(), key=lambda n: order.get(n, len(order)))
        return concat([read_table_file(self.chunk_path(n), self.kinds) for n in names], self.kinds)

    @property
    def complete(self) -> bool:
        return not self.pending()

    def runs_path(self) -> Path:
        return self.folder / ("runs" + _ext(self.spec.table_format))

    def finalize(self) -> Path:
        """Write the merged per-run table (all chunks in order)."""
        path = self.runs_path()
        _write_atomic(path, table_bytes(self.read_runs(), self.kinds, self.spec.table_format))
        return path


def create(folder: Path, spec: CampaignSpec, command: str = "") -> Campaign:
    """Make a new campaign folder (missing or empty), written atomically."""
    folder = Path(folder)
    if folder.exists():
        if not folder.is_dir():
            raise ConfigError(f"output '{folder}': exists and is not a folder")
        if (folder / MARKER).exists():
            raise ConfigError(f"output '{folder}': already holds a campaign; continue it with "
                              f"'aeromanip campaign resume {folder}' or choose another --out")
        if any(folder.iterdir()):
            raise ConfigError(f"output '{folder}': exists and is not empty; choose another --out")
    meta = {
        "version": __version__,
        "source_hash": source_hash(),
        "command": command,
        "columns": column_kinds(spec),
        "spec": spec_to_document(spec),
    }
    parent = folder.absolute().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=TMP_PREFIX + folder.name + ".", dir=parent))
    except OSError as exc:
        raise ConfigError(f"output '{folder}': cannot write there ({exc.strerror})") from None
    try:
        os.chmod(tmp, 0o755)
        (tmp / CHUNKS).mkdir()
        (tmp / "spec.toml").write_text(spec.source, encoding="utf-8")
        with open(tmp / MARKER, "w", encoding="utf-8") as fh:
            fh.write(json.dumps(meta, indent=1, default=_json_default))
            fh.flush()
            os.fsync(fh.fileno())
        if folder.exists():
            folder.rmdir()  # empty, checked above
        os.replace(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return Campaign(folder, spec, meta)


def _json_default(o):
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def open_campaign(folder: Path, allow_code_change: bool = False) -> Campaign:
    """Open an existing campaign folder; refuses one made by other code unless allowed."""
    folder = Path(folder)
    if not folder.exists():
        raise ConfigError(f"campaign '{folder}': not found")
    if not (folder / MARKER).is_file():
        raise ConfigError(f"campaign '{folder}': not a campaign folder (no {MARKER})")
    try:
        meta = json.loads((folder / MARKER).read_text(encoding="utf-8"))
        spec = spec_from_stored(meta["spec"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"campaign '{folder}': {MARKER} is damaged ({type(exc).__name__}: {exc})") from None
    if not allow_code_change and meta.get("source_hash") != source_hash():
        raise ConfigError(
            f"campaign '{folder}': started by aeromanip {meta.get('version')} (sources {meta.get('source_hash')}), "
            f"this is {__version__} (sources {source_hash()}); its runs could differ from the finished ones "
            "(pass --allow-code-change to continue anyway)"
        )
    if not (folder / CHUNKS).is_dir():
        (folder / CHUNKS).mkdir()
    return Campaign(folder, spec, meta)
