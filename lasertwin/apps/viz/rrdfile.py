"""Writing a .rrd file that a viewer can draw at once: series first, few chunks, atomically.

A viewer reads a file front to back and draws a plot only once the plot's chunks have arrived,
and each chunk costs it a fixed overhead.  So the final file is written in this order, with the
default blueprint ahead of everything (Rerun's file sink puts it first):

1. what ``first(rec)`` logs: the legend, the config, overlay keys and the time series
   (``send_columns``: one chunk per series);
2. the static chunks of the staging file (robot meshes, specimen mesh, camera pose...);
3. its temporal chunks, compacted (:data:`COMPACTION`) and sorted by their first time, so that
   the start of the trial is complete first.

The staging file holds what was logged during the run; its recorder batches by size only
(:data:`STAGING_BATCHER`), so that how the chunks fall depends on the data, not on how fast the
run went.  The result goes to a temporary file beside the target and is renamed into place.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any, Callable

__all__ = ["COMPACTION_MAX_BYTES", "COMPACTION_MAX_ROWS", "staging_batcher", "temp_beside", "write_ordered"]

#: Largest compacted chunk [bytes]: 1 MiB, so that a 90 s trial's camera frames (~5 MB) come in
#: a handful of pieces and the first one is drawn while the rest loads.
COMPACTION_MAX_BYTES = 1 << 20
#: Most rows in a compacted chunk (a 90 s trial at 10 Hz has 900 snapshots).
COMPACTION_MAX_ROWS = 4096


def staging_batcher() -> Any:
    """Batcher of a staging recorder: flush at 1 MiB or 4096 rows per entity, never on a timer."""
    import rerun as rr

    return rr.ChunkBatcherConfig(flush_tick=1e9, flush_num_bytes=COMPACTION_MAX_BYTES, flush_num_rows=COMPACTION_MAX_ROWS)


def temp_beside(target: Path, tag: str) -> str:
    """A new empty file ``.<name>.<tag>.*.tmp`` beside ``target`` with the usual file mode."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.{tag}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would survive the rename
    return tmp


def _first_time(chunk: Any) -> int:
    """Earliest ``sim_time`` of a chunk [ns] (-1 without that timeline)."""
    batch = chunk.to_record_batch()
    if "sim_time" not in batch.schema.names or batch.num_rows == 0:
        return -1
    return int(batch.column("sim_time").cast("int64").to_numpy(zero_copy_only=False).min())


def write_ordered(target: Path, *, application_id: str, recording_id: str, blueprint: Any,
                  first: Callable[[Any], None], staging: str | None = None,
                  skip_entities: tuple[str, ...] = ()) -> Path:
    """Write ``target`` (.rrd) in the order of the module docstring; ``staging``: a .rrd whose
    chunks follow ``first``'s (entities starting with one of ``skip_entities`` left out).
    Atomic: on any error nothing is left at ``target`` (nor any temporary file)."""
    import rerun as rr
    from rerun.chunk import OptimizationProfile, RrdReader

    static: list[Any] = []
    temporal: list[Any] = []
    if staging is not None:
        reader = RrdReader(staging)
        entries = reader.recordings()
        if entries:
            store = reader.stream(store=entries[0]).collect(
                optimize=OptimizationProfile(max_bytes=COMPACTION_MAX_BYTES, max_rows=COMPACTION_MAX_ROWS))
            for chunk in store.stream().to_chunks():
                if chunk.is_empty or any(chunk.entity_path.startswith(p) for p in skip_entities):
                    continue
                (static if chunk.is_static else temporal).append(chunk)
            static.sort(key=lambda c: c.entity_path)
            temporal.sort(key=lambda c: (_first_time(c), c.entity_path))
    tmp = temp_beside(target, "final")
    rec = rr.RecordingStream(application_id, recording_id=recording_id, send_properties=False,
                             batcher_config=staging_batcher())
    try:
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        rec.set_sinks(rr.FileSink(tmp), default_blueprint=blueprint)
        first(rec)
        rec.flush()
        if static:
            rec.send_chunks(static)
        if temporal:
            rec.send_chunks(temporal)
        rec.flush()
        rec.disconnect()
        os.replace(tmp, target)
    except BaseException:
        try:
            rec.disconnect()
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        raise
    return target
