"""`snakemake --lint`, failing on every lint except the one this workflow addresses.

Snakemake asks for a conda environment or a container per rule and exits 1 while
any rule has none. Here every rule runs in the one venv that environment.lock pins
with hashes, so that lint is addressed, not fixed (see the Snakefile's header).
Every other lint, and any error, fails: the exit status is 1 and the full output
is printed.
"""

from __future__ import annotations

import re
import subprocess
import sys

ADDRESSED = re.compile(r"conda|container", re.I)


def main() -> int:
    """Run the lint; return 0 iff it found nothing but the addressed lint."""
    proc = subprocess.run(
        [sys.executable, "-m", "snakemake", "--lint"], capture_output=True, text=True
    )
    out = proc.stdout + proc.stderr
    lints = re.findall(r"^\s*\* (.*)$", out, re.M)
    unaddressed = [line for line in lints if not ADDRESSED.search(line)]
    # A non-zero exit with no lint at all is an error (a Snakefile that does not parse).
    if unaddressed or (proc.returncode != 0 and not lints):
        sys.stderr.write(out)
        sys.stderr.write(f"snakemake --lint: {len(unaddressed)} unaddressed lint(s)\n")
        return 1
    print(f"snakemake --lint: clean ({len(lints)} addressed conda/container lints)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
