"""Experiment configs: named presets and dotted command-line overrides.

`load_preset("ascent")` runs experiments/configs/ascent.py's `get_config()`;
a path to any .py with `get_config()` works too. `apply_overrides` takes
`--config.ppo.num_timesteps=1e6`-style pairs: the key must exist (typos get
the closest known keys) and the value is parsed as the existing field's type,
as ml_collections' config flags do, but with one-line errors.

The env and PPO modules (and with them MJX) are imported only when a config
is built or checked, so `--help` and argument errors stay quick.
"""

import ast
import difflib
import importlib.util
import pathlib

import ml_collections

from quadchair import compat
from quadchair import constants
from quadchair import validation

PRESET_DIR = constants.REPO_ROOT / "experiments" / "configs"


class ConfigError(ValueError):
  """A bad preset name, override key or value; the message names the fix."""


def _env_and_ppo():
  """The env and ppo modules, imported on first use (they import MJX)."""
  compat.import_mjx_quietly()
  # pylint: disable=import-outside-toplevel
  from quadchair import env as env_lib
  from quadchair import ppo

  return env_lib, ppo


def base_config(task: str = "ascent") -> ml_collections.ConfigDict:
  """The full config of a training run."""
  env_lib, ppo = _env_and_ppo()
  c = ml_collections.ConfigDict()
  c.name = task
  c.env = env_lib.default_config(task)
  c.ppo = ppo.default_config()
  c.train = ml_collections.ConfigDict()
  c.train.checkpoint_every_steps = 20_000_000  # env steps
  c.train.keep_checkpoints = 3
  c.train.log_every_iterations = 1
  c.train.tensorboard = True
  # Checkpoints hold the envs' physics state (an exact resume on the same
  # backend and env count); False keeps them small (policy, optimiser,
  # curriculum levels: what a device call brings back), and a resume then
  # restarts the envs at their saved levels.
  c.train.checkpoint_env = True
  # A run ends before num_timesteps once its task is learnt: the curriculum
  # table's success rate at the top level (over >= curriculum.min_episodes
  # episodes, every level passed) at least this, for `stop_iterations` PPO
  # iterations in a row. 0 = train to num_timesteps.
  c.train.stop_top_success = 0.0
  c.train.stop_iterations = 5
  # Exams (quadchair/exam.py): every `exam_every_steps` env steps (0 = none)
  # once the curriculum's frontier is at least `exam_from_frontier`, the
  # mean-action policy plays `exam_episodes` episodes at full difficulty as
  # the evaluator judges them; the run ends once an exam's success is at
  # least `stop_exam_success` (0 = exams never end it).
  c.train.exam_every_steps = 0
  c.train.exam_episodes = 128
  c.train.exam_from_frontier = 0
  c.train.stop_exam_success = 0.0
  # The PPO layout a run uses instead of the preset's when it trains on a
  # CPU (C MuJoCo physics): a GPU preset's 8192 envs would not fit the
  # cores. 0 keeps the preset's value; a --config.ppo.* flag always wins.
  c.cpu = ml_collections.ConfigDict()
  c.cpu.num_envs = 256
  c.cpu.batch_size = 256
  c.cpu.num_minibatches = 8
  c.cpu.num_updates_per_batch = 4
  c.cpu.learning_rate_schedule = "fixed"
  return c


def presets() -> list[str]:
  return sorted(p.stem for p in PRESET_DIR.glob("*.py") if p.stem[0] != "_")


def load_preset(name: str) -> ml_collections.ConfigDict:
  """Returns the ConfigDict of a preset name or a config file path."""
  path = pathlib.Path(name)
  if path.suffix == ".py" and not path.is_file():
    raise ConfigError(
        f"config file {name} not found: give an existing .py file with"
        f" get_config(), or a preset ({', '.join(presets())})"
    )
  if path.suffix != ".py":
    path = PRESET_DIR / f"{name}.py"
  if not path.is_file():
    raise ConfigError(
        f"unknown preset {name!r}: choose one of {', '.join(presets())} or"
        " give a path to a .py file with get_config()"
    )
  spec = importlib.util.spec_from_file_location(f"_preset_{path.stem}", path)
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  if not hasattr(module, "get_config"):
    raise ConfigError(f"{path} has no get_config() function")
  return module.get_config()


def _flat_keys(c, prefix=""):
  for k, v in c.items():
    key = f"{prefix}{k}"
    if isinstance(v, ml_collections.ConfigDict):
      yield from _flat_keys(v, key + ".")
    else:
      yield key


def _parse(raw: str, current, key: str):
  """Parses `raw` as the type of `current`."""
  kind = type(current)
  try:
    if isinstance(current, bool):
      low = raw.strip().lower()
      if low in ("true", "1", "yes"):
        return True
      if low in ("false", "0", "no"):
        return False
      raise ValueError
    if isinstance(current, int):
      value = ast.literal_eval(raw.replace("_", ""))
      if isinstance(value, float) and value.is_integer():
        value = int(value)
      if not isinstance(value, int) or isinstance(value, bool):
        raise ValueError
      return value
    if isinstance(current, float):
      return float(raw)
    if isinstance(current, str):
      return raw
    if isinstance(current, (tuple, list)):
      value = ast.literal_eval(raw)
      if not isinstance(value, (tuple, list)):
        value = (value,)
      if current and not all(
          isinstance(v, (int, float)) == isinstance(current[0], (int, float))
          for v in value
      ):
        raise ValueError
      return kind(value)
    if current is None:
      return ast.literal_eval(raw)
  except (ValueError, SyntaxError):
    pass
  raise ConfigError(
      f"--config.{key}={raw!r}: expected {kind.__name__} (like {current!r})"
  )


def apply_overrides(c: ml_collections.ConfigDict, overrides):
  """Applies [(dotted key, raw value)] to a copy of `c`."""
  c = ml_collections.ConfigDict(c.to_dict())
  keys = list(_flat_keys(c))
  for key, raw in overrides:
    if key not in keys:
      close = difflib.get_close_matches(key, keys, n=3, cutoff=0.5)
      hint = f"; did you mean {', '.join(close)}?" if close else ""
      raise ConfigError(f"unknown config key {key!r}{hint}")
    *parents, leaf = key.split(".")
    node = c
    for p in parents:
      node = node[p]
    node[leaf] = _parse(raw, node[leaf], key)
  return c


def overrides_from(args) -> list:
  """['--config.a.b=v', ...] (argparse's leftovers) -> [('a.b', 'v'), ...];
  anything else is refused with one line."""
  for a in args:
    if not a.startswith("--config."):
      raise ConfigError(f"unknown argument {a!r}; see --help")
  return [split_override(a) for a in args]


def split_override(arg: str):
  """'--config.a.b=v' -> ('a.b', 'v'); raises on a malformed flag."""
  body = arg[len("--config."):]
  if "=" not in body:
    raise ConfigError(f"{arg}: write overrides as --config.KEY=VALUE")
  key, raw = body.split("=", 1)
  return key, raw


def validate(c: ml_collections.ConfigDict, device_count: int) -> None:
  """Checks env and PPO settings before anything heavy is built."""
  env_lib, ppo = _env_and_ppo()
  try:
    validation.check_finite(c)
    env_lib.check_config(c.env)
    ppo.check_layout(c.ppo, device_count)
    ppo.check_ranges(c.ppo)
  except ValueError as e:
    raise ConfigError(str(e)) from None
  if c.ppo.num_timesteps <= 0:
    raise ConfigError("ppo.num_timesteps must be positive")
  if not 0 <= c.train.stop_top_success <= 1 or c.train.stop_iterations < 1:
    raise ConfigError(
        f"train.stop_top_success={c.train.stop_top_success} must lie in"
        f" [0, 1] (0 = off) and train.stop_iterations="
        f"{c.train.stop_iterations} be >= 1")
  _check_exams(c.train, c.env.curriculum)


def _check_exams(t, cur) -> None:
  top = cur.distance_levels + cur.kick_levels - 1
  if t.exam_every_steps and cur.enabled and t.exam_from_frontier > top:
    raise ConfigError(
        f"train.exam_from_frontier={t.exam_from_frontier} lies above the"
        f" curriculum's top level ({top}): exams would never start")
  if t.exam_every_steps < 0 or t.exam_episodes < 1:
    raise ConfigError(
        f"train.exam_every_steps={t.exam_every_steps} must be >= 0 (0 = no"
        f" exams) and train.exam_episodes={t.exam_episodes} >= 1")
  if not 0 <= t.stop_exam_success <= 1:
    raise ConfigError(
        f"train.stop_exam_success={t.stop_exam_success} must lie in [0, 1]"
        " (0 = off)")
  if t.stop_exam_success > 0 and t.exam_every_steps == 0:
    raise ConfigError(
        f"train.stop_exam_success={t.stop_exam_success} needs exams: set"
        " train.exam_every_steps > 0")
