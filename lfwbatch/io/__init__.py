"""Recordings in, results out.

- :mod:`~lfwbatch.io.recording`: ``read_weld``, ``write_weld``, ``find_weld_files``.
- :mod:`~lfwbatch.io.options`: ``ReadOptions`` (channel map, metadata defaults, repair, resample).
- :mod:`~lfwbatch.io.channel_map`: TOML channel maps for exports with other names and units.
- :mod:`~lfwbatch.io.check`: ``check_file``/``check_paths``, every problem of every file.
- :mod:`~lfwbatch.io.phases`: ``detect_phases``, the weld-cycle phases from the recording.
- :mod:`~lfwbatch.io.store`: the results store (atomic Parquet/JSON, safe names, partitions).

Below them: ``raw`` (file access), ``metadata`` and ``validate`` (contract checks),
``repair`` (NaN runs, resampling), ``problems`` (collected problems), ``weld`` (the Weld).
"""
