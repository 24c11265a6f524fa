#!/usr/bin/env bash
# The same nightly run on a dask.distributed cluster (pip install 'lfwbatch[cluster]').
#
# Every worker must see the archive, the state folder, the limits database and the machine
# sheet at the same paths (a shared file system): tasks carry paths, not data, and each
# worker loads the sheet and the limits once. Results are identical to a run on one machine.
# Start the cluster once, for example:
#   on the scheduler host:  dask scheduler --port 8786
#   on each worker host:    XDG_CACHE_HOME=/var/lib/lfwbatch/state/cache \
#                           MALLOC_MMAP_THRESHOLD_=33554432 MALLOC_TRIM_THRESHOLD_=268435456 \
#                               dask worker tcp://SCHEDULER:8786 --nworkers 2 --nthreads 1
# XDG_CACHE_HOME is nightly.sh's LFW_CACHE_DIR (default LFW_STATE/cache, on the shared file
# system): the workers compile the model, and nightly.sh does not start them, so they must
# be given it themselves; without it each worker host compiles under its own ~/.cache, and
# a worker whose HOME is not writable compiles at every start (a minute or more each).
# The MALLOC_ settings are those lfwbatch gives its own workers (lfwbatch/batch/heap.py):
# a weld's arrays reuse the last weld's memory instead of faulting in fresh pages (about
# 8 % of the CPU per weld, measured).
# then schedule this script from cron instead of nightly.sh, with LFW_SCHEDULER (the
# scheduler's address, e.g. tcp://scheduler:8786) set in the environment or nightly.sh's
# settings file; nightly.sh exits 2 naming it when it is not.
set -euo pipefail
export LFW_BACKEND=dask
exec "$(dirname "$0")/nightly.sh" "$@"
