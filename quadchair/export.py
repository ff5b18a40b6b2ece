"""Export a trained policy (parameters + metadata only) for shipping.

  python -m quadchair.export WORKDIR_OR_CHECKPOINT OUT_DIR [--force]

OUT_DIR then loads with `quadchair.checkpoint.load_policy` and works with
`python -m quadchair.evaluate OUT_DIR`. An existing OUT_DIR is replaced only
with --force, and only once the new export is complete.
"""

import argparse
import sys

from quadchair import checkpoint


def main(argv=None) -> int:
  first, rest = __doc__.split("\n", 1)
  p = argparse.ArgumentParser(
      prog="python -m quadchair.export", description=first, epilog=rest,
      formatter_class=argparse.RawDescriptionHelpFormatter,
      allow_abbrev=False,
  )
  p.add_argument("source", help="a training workdir, a checkpoints/<step>"
                 " folder or an export")
  p.add_argument("out", help="folder to write (params/ and meta.json)")
  p.add_argument("--force", action="store_true",
                 help="replace OUT if it exists")
  args = p.parse_args(argv)
  try:
    _, params, meta = checkpoint.load_policy(args.source)
    checkpoint.export_policy(args.out, params, meta, overwrite=args.force)
  except checkpoint.CheckpointError as e:
    print(f"error: {e}", file=sys.stderr)
    return 2
  print(f"exported {meta.get('env_steps', '?')} env-step policy to {args.out}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
