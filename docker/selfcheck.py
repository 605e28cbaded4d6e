"""Run in the image (at build time, by docker/Dockerfile): is everything the service and the CLI look for where
they look for it? Prints where, or one sentence saying what is missing and exits 1."""

from __future__ import annotations

import sys

from groundstation.commands.demo import DEMO_SPILL
from groundstation.errors import InputError
from groundstation.io.profiles import DEFAULT_PROFILES_PATH
from groundstation.web_assets import web_root


def main() -> int:
    try:
        web = web_root({})
    except InputError as exc:
        print(f"image check: {exc}", file=sys.stderr)
        return 1
    missing = [str(p) for p in (DEFAULT_PROFILES_PATH, DEMO_SPILL) if not p.is_file()]
    if missing:
        print(f"image check: the shipped missions are missing ({', '.join(missing)}); copy missions/ beside web/",
              file=sys.stderr)
        return 1
    print(f"image check: dashboard at {web}, missions at {DEFAULT_PROFILES_PATH.parent}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
