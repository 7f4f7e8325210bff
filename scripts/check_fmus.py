"""Validate each FMU in a folder with fmpy and run its default experiment: the main job's check
that what `ipc bundle` wrote is loadable by an independent FMI master."""
import sys
import time
from pathlib import Path

import fmpy
from fmpy.validation import validate_fmu


def main(folder: str) -> int:
    fmus = sorted(Path(folder).glob("*.fmu"))
    if not fmus:
        print(f"no .fmu files in {folder}", file=sys.stderr)
        return 1
    failed = False
    for fmu in fmus:
        problems = validate_fmu(str(fmu))
        md = fmpy.read_model_description(str(fmu))
        start = time.perf_counter()
        result = fmpy.simulate_fmu(str(fmu))
        elapsed = time.perf_counter() - start
        print(f"{fmu.name}: fmpy validation: {len(problems)} problem(s); "
              f"{len(md.modelVariables)} variables; default experiment "
              f"{md.defaultExperiment.stopTime} s in {len(result)} points ({elapsed:.2f} s wall)")
        for p in problems:
            print(f"  {p}")
        failed |= bool(problems)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "target/fmu"))
