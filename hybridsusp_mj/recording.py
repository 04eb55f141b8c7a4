"""What a run records: :class:`Recording` (signals over time), sinks that stream rows to disk,
and :class:`RowBuffer`, the buffer the run loop writes its rows into."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from hybridsusp_mj.atomic_files import atomic_path

__all__ = ["Recording", "RecordingSink", "NpyChunkSink", "RowBuffer"]


@dataclass
class Recording:
    """Signals recorded at every control tick: ``signals[name]`` is a float array over ``time``."""

    time: np.ndarray
    signals: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"no signal {name!r}; recorded: {', '.join(sorted(self.signals))}") from None


class RecordingSink(Protocol):
    """Receives recorded rows in chunks: ``write(time, signals)`` then ``close()``."""

    def write(self, time: np.ndarray, signals: dict[str, np.ndarray]) -> None: ...

    def close(self) -> None: ...


class NpyChunkSink:
    """Writes each chunk of recorded rows as ``folder/chunk_000000.npz`` (uncompressed numpy, one
    array per signal plus ``time``, each file whole or absent); :meth:`load` concatenates them
    back into a Recording."""

    def __init__(self, folder: Path | str, chunk_rows: int = 10_000) -> None:
        if not (isinstance(chunk_rows, int) and chunk_rows >= 1):
            raise ValueError(f"chunk_rows must be an integer >= 1, got {chunk_rows!r}")
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.chunk_rows = chunk_rows
        self.chunks = 0
        self.rows = 0

    def write(self, time: np.ndarray, signals: dict[str, np.ndarray]) -> None:
        if time.size == 0:
            return
        with atomic_path(self.folder / f"chunk_{self.chunks:06d}.npz") as temporary:
            np.savez(temporary, time=time, **signals)
        self.chunks += 1
        self.rows += time.size

    def close(self) -> None:
        pass

    def files(self) -> list[Path]:
        return sorted(self.folder.glob("chunk_*.npz"))

    def load(self) -> Recording:
        """All chunks written so far as one Recording (for runs that fit in memory)."""
        times, signals = [], {}
        for path in self.files():
            with np.load(path) as z:
                times.append(z["time"])
                for key in z.files:
                    if key != "time":
                        signals.setdefault(key, []).append(z[key])
        return Recording(
            time=np.concatenate(times) if times else np.empty(0),
            signals={k: np.concatenate(v) for k, v in signals.items()},
        )


class RowBuffer:
    """The rows of one run as the run loop fills them: ``times[k]`` and ``rows[signal, k]`` for
    ``k`` below the loop's row count. With a sink it holds ``capacity`` rows at a time and
    :meth:`flush` hands them over when it is full."""

    def __init__(self, names: tuple[str, ...], capacity: int, sink: RecordingSink | None) -> None:
        self.names = names
        self.column = {name: j for j, name in enumerate(names)}
        self.times = np.empty(capacity)
        self.rows = np.full((len(names), capacity), np.nan)
        self.sink = sink
        self.flushed_ahead = False
        """The buffer went to the sink before its next row was checked."""

    @property
    def capacity(self) -> int:
        return self.times.size

    def recording(self, count: int) -> Recording:
        """The first ``count`` rows (views on the buffer)."""
        return Recording(time=self.times[:count], signals={n: self.rows[j, :count] for j, n in enumerate(self.names)})

    def flush(self, count: int) -> None:
        """The first ``count`` rows (copies) to the sink; the caller starts the buffer again."""
        self.sink.write(self.times[:count].copy(),
                        {n: self.rows[j, :count].copy() for j, n in enumerate(self.names)})

    def close(self, count: int) -> Recording:
        """The run's result after its last row: what is left goes to the sink, which closes (the
        result is then empty), or the rows themselves."""
        if self.sink is None:
            return self.recording(count)
        if not (self.flushed_ahead and count == 0):
            self.flush(count)
        self.sink.close()
        return self.recording(0)
