"""Export a trained policy (parameters + metadata only) for shipping.

  python -m quadchair.export WORKDIR_OR_CHECKPOINT OUT_DIR

OUT_DIR then loads with `quadchair.checkpoint.load_policy` and works with
`python -m quadchair.evaluate OUT_DIR`.
"""

import argparse
import sys

from quadchair import checkpoint


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("source")
  p.add_argument("out")
  args = p.parse_args(argv)
  try:
    _, params, meta = checkpoint.load_policy(args.source)
  except checkpoint.CheckpointError as e:
    print(f"error: {e}", file=sys.stderr)
    return 2
  checkpoint.export_policy(args.out, params, meta)
  print(f"exported {meta.get('env_steps', '?')} env-step policy to {args.out}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
