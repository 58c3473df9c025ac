"""Property-based fuzz suite: malformed scenes, GTI / VPG cases, zoo registries, config.json files and
calibrations through the loaders (in-process) and the CLI (subprocess).

Property: a loader returns or raises an IosgError whose text names the file (and is not huge), never another
exception; 'iosg scenes validate' exits 0 or 1, the other commands 0 or 2, without a traceback, naming the
file; 'scenes import-gti' leaves nothing at --out when it fails, and what it writes loads.

    pytest tests/fuzz                                   # default: 30 examples per property, 5 via the CLI
    IOSG_FUZZ_EXAMPLES=1000 pytest tests/fuzz           # long run (200 via the CLI); or --fuzz-examples 1000
    IOSG_FUZZ_SEED=7 IOSG_FUZZ_EXAMPLES=1000 pytest tests/fuzz    # other inputs (reproducible for seed 7)
    pytest -m "not fuzz"                                # everything else

Budget and knobs: harness.py; the inputs: strategies.py.
"""
