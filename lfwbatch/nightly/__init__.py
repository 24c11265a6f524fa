"""The nightly run over a weld archive: incremental, resumable, one morning page."""
