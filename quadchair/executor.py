"""Where batch work runs: this machine's process pool, or a Ray cluster.

Evaluation episodes, grid cells and trips go through one interface:
`Executor.map(job, items)` yields (item, result) pairs as each item
finishes. A `Job` builds its per-process state once (`setup(*args)`, e.g. an
evaluate.Worker) and runs `run(state, item)` for each item, so the same
items give the same results, bit for bit, whichever executor ran them.

`LocalPool` is the default: this process for one worker, else a spawn pool;
nothing to start. `RayExecutor` runs items on Ray actors, one CPU each and
one item at a time: a `Policy` argument travels once per node through the
object store, each actor builds a job's state once, and an item whose
worker died (or whose node left) is run again on whichever actor is free,
at most `retries` times, then comes back as `Failed`.
"""

import collections
import dataclasses
import hashlib
import multiprocessing
import os
import pathlib
import shutil
import socket
import tempfile
import time
import warnings
from typing import Any, Callable, Iterator

EXECUTORS = ("pool", "ray")
RAY_EXTRA = 'install the ray extra: pip install -e ".[ray]"'
STATES_KEPT = 2  # job states an actor keeps (a grid runs cell after cell)
OBJECT_STORE_BYTES = 256 * 2**20  # a local instance's store: policies only
REPING_S = 0.5  # wait before asking a restarting actor again


class ExecutorError(ValueError):
  """Bad executor settings, or a cluster that cannot run the job."""


@dataclasses.dataclass(frozen=True)
class Policy:
  """A Job argument naming a policy (workdir, checkpoint or export).

  The job's setup gets a path: this one locally, a copy of the policy's
  export on a Ray node.
  """

  path: str
  ref: Any = None  # Ray: the export's files in the object store
  digest: str = ""  # SHA-256 of those files: the node's copy's name


@dataclasses.dataclass(frozen=True)
class Job:
  """Per-process state `setup(*args)`, then `run(state, item)` per item.

  Both travel by name (module-level functions or classes); `args` are
  picklable and hashable, `Policy` ones included.
  """

  setup: Callable
  args: tuple
  run: Callable


@dataclasses.dataclass(frozen=True)
class Failed:
  """An item whose worker died on every one of its `attempts`."""

  item: Any
  attempts: int
  error: str


@dataclasses.dataclass(frozen=True)
class Fault:
  """Fault injection, off unless given (tests): a Ray actor exits as a
  crash would when it is given an item of `deaths` ({item: times}), the
  first `times` times, counted as files in `marks`/ITEM (a folder the
  actors of one machine share)."""

  deaths: dict
  marks: str

  def strikes(self, item) -> bool:
    if item not in self.deaths:
      return False
    marks = pathlib.Path(self.marks) / str(item)
    marks.mkdir(parents=True, exist_ok=True)
    if len(list(marks.iterdir())) >= self.deaths[item]:
      return False
    (marks / f"{os.getpid()}-{time.monotonic_ns()}").touch()
    return True


def _local(args: tuple) -> tuple:
  return tuple(a.path if isinstance(a, Policy) else a for a in args)


class Executor:
  """Runs a Job's items; yields (item, result or Failed) as each ends.

  `here`: the job's state already built in this process, which a run in
  this process reuses. A context manager: leaving it frees the workers.
  """

  def map(self, job: Job, items, here=None) -> Iterator[tuple[Any, Any]]:
    raise NotImplementedError

  def close(self) -> None:
    """Frees the workers; the executor is not used afterwards."""

  def __enter__(self):
    return self

  def __exit__(self, *exc):
    self.close()


# --------------------------------------------------------------------------
# This machine
# --------------------------------------------------------------------------

_STATE = None  # (job, its state or the exception building it raised)


def _init_process(job: Job):
  """Pool initializer; a failure is kept for `_run_in_process` to raise.

  A pool respawns a worker whose initializer raises, without end.
  """
  global _STATE  # pylint: disable=global-statement
  try:
    _STATE = job, job.setup(*_local(job.args))
  except Exception as e:  # pylint: disable=broad-except
    _STATE = job, e


def _run_in_process(item):
  job, state = _STATE
  if isinstance(state, Exception):
    raise state
  return item, job.run(state, item)


class LocalPool(Executor):
  """This process for one worker, else a spawn pool of `workers`."""

  def __init__(self, workers: int = 1):
    self.workers = workers

  def map(self, job, items, here=None):
    if self.workers <= 1:
      state = job.setup(*_local(job.args)) if here is None else here
      for item in items:
        yield item, job.run(state, item)
      return
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(self.workers, _init_process, (job,)) as pool:
      yield from pool.imap_unordered(_run_in_process, items)


# --------------------------------------------------------------------------
# Ray
# --------------------------------------------------------------------------


def _import_ray():
  try:
    import ray  # pylint: disable=import-outside-toplevel
  except ImportError:
    raise ExecutorError(RAY_EXTRA) from None
  return ray


def _policy_files(path: str) -> dict[str, bytes]:
  """{relative path: bytes} of the export of `path`'s policy (meta.json
  and params/, what checkpoint.load_policy reads); a workdir's or a
  checkpoint's is exported first."""
  from quadchair import checkpoint  # pylint: disable=import-outside-toplevel

  src = pathlib.Path(path)
  with tempfile.TemporaryDirectory() as tmp:
    if not (src / "params").is_dir():
      _, params, meta = checkpoint.load_policy(src)
      src = pathlib.Path(tmp) / "policy"
      checkpoint.export_policy(src, params, meta)
    files = [src / "meta.json", *sorted((src / "params").rglob("*"))]
    return {str(f.relative_to(src)): f.read_bytes() for f in files
            if f.is_file()}


def _digest(files: dict[str, bytes]) -> str:
  h = hashlib.sha256()
  for name in sorted(files):
    h.update(name.encode() + b"\0" + files[name])
  return h.hexdigest()


def _materialize(arg):
  """A Policy argument as a folder on this node, written once per node."""
  if not isinstance(arg, Policy) or arg.ref is None:
    return _local((arg,))[0]
  import ray  # pylint: disable=import-outside-toplevel

  root = pathlib.Path(tempfile.gettempdir()) / "quadchair-policies"
  folder = root / arg.digest
  if not folder.is_dir():
    root.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(dir=root, prefix=".partial-"))
    for name, data in ray.get(arg.ref).items():
      (tmp / name).parent.mkdir(parents=True, exist_ok=True)
      (tmp / name).write_bytes(data)
    try:
      os.replace(tmp, folder)
    except OSError:  # another actor of this node was first
      shutil.rmtree(tmp, ignore_errors=True)
  return str(folder)


class _Runner:
  """A Ray actor: builds each job's state once, runs one item at a time."""

  def __init__(self, fault: Fault | None = None):
    self._fault = fault
    self._states = collections.OrderedDict()  # job ref hex -> (job, state)

  def ready(self) -> bool:
    return True

  def run(self, boxed: tuple, item):
    """`boxed`: (the job's ObjectRef,), fetched when first seen here."""
    if self._fault is not None and self._fault.strikes(item):
      os._exit(70)  # pylint: disable=protected-access
    import ray  # pylint: disable=import-outside-toplevel

    (ref,) = boxed
    key = ref.hex()
    if key not in self._states:
      job = ray.get(ref)
      self._states[key] = job, job.setup(*map(_materialize, job.args))
      while len(self._states) > STATES_KEPT:
        self._states.popitem(last=False)
    self._states.move_to_end(key)
    job, state = self._states[key]
    return job.run(state, item)


def _probe(address: str) -> None:
  """One line at once when nothing listens at host:port (ray.init would
  wait for minutes); other forms ("auto") are left to ray.init."""
  host, sep, port = address.removeprefix("ray://").rpartition(":")
  if not sep or not port.isdigit():
    return
  try:
    socket.create_connection((host, int(port)), timeout=5).close()
  except OSError as e:
    raise ExecutorError(
        f"--ray-address {address}: nothing answers there"
        f" ({e.strerror or e}); start a cluster (`ray start --head`) or"
        " give its address"
    ) from None


def _connect(ray, address: str | None, workers: int) -> bool:
  """Connects this process to Ray; True when it made the connection (a
  local instance of `workers` CPUs, or the cluster at `address`)."""
  if ray.is_initialized():
    return False
  quiet = {"logging_level": "WARNING", "log_to_driver": False}
  try:
    with warnings.catch_warnings():
      # Ray starts its processes by fork and exec: none runs JAX forked.
      warnings.filterwarnings("ignore", "os.fork", RuntimeWarning)
      if address:
        ray.init(address=address, **quiet)
      else:
        ray.init(address="local", num_cpus=workers, include_dashboard=False,
                 object_store_memory=OBJECT_STORE_BYTES, **quiet)
  except (ConnectionError, ValueError, RuntimeError) as e:
    first = (str(e).splitlines() or [type(e).__name__])[0]
    raise ExecutorError(f"--ray-address {address}: {first}" if address
                        else f"cannot start Ray here: {first}") from None
  return True


class RayExecutor(Executor):
  """`workers` Ray actors of one CPU each, on a local instance of that
  many CPUs or on the cluster at `address` (e.g. "auto", "host:6379").

  Nothing starts before the first map: a finished grid starts no Ray.
  """

  def __init__(self, workers: int, address: str | None = None,
               retries: int = 2, fault: Fault | None = None):
    if retries < 0:
      raise ExecutorError(f"--retries {retries}: must be >= 0")
    if address:
      _probe(address)
    ray = self._ray = _import_ray()
    self.workers, self.address, self.retries = workers, address, retries
    self._fault = fault
    self._lost = (ray.exceptions.RayActorError,
                  ray.exceptions.WorkerCrashedError,
                  ray.exceptions.ObjectLostError,
                  ray.exceptions.NodeDiedError)
    self._owned = False  # whether close() disconnects
    self._actors = []
    self._idle = []
    self._pings = {}  # ready() ref -> actor not known to be up yet
    self._jobs = {}  # job -> ObjectRef of it with its policies shipped
    self._policies = {}  # path -> Policy with its ref

  def _start(self):
    ray = self._ray
    self._owned = _connect(ray, self.address, self.workers)
    # Ray restarts a dead actor (anywhere there is room); the item it was
    # running is ours to run again, on any actor.
    runner = ray.remote(num_cpus=1, max_restarts=-1,
                        max_task_retries=0)(_Runner)
    self._actors = [runner.remote(self._fault) for _ in range(self.workers)]
    for actor in self._actors:
      self._ping(actor)

  def _ping(self, actor):
    self._pings[actor.ready.remote()] = actor

  def _answered(self, ref):
    """An actor's ready() returned: idle again, still restarting, or gone."""
    actor = self._pings.pop(ref)
    try:
      self._ray.get(ref)
    except self._ray.exceptions.ActorDiedError:
      return  # killed for good
    except self._lost:
      time.sleep(REPING_S)
      self._ping(actor)
      return
    self._idle.append(actor)

  def _shipped(self, arg):
    if not isinstance(arg, Policy):
      return arg
    if arg.path not in self._policies:
      files = _policy_files(arg.path)
      self._policies[arg.path] = Policy(arg.path, self._ray.put(files),
                                        _digest(files))
    return self._policies[arg.path]

  def _job_ref(self, job: Job):
    if job not in self._jobs:
      shipped = dataclasses.replace(
          job, args=tuple(map(self._shipped, job.args)))
      self._jobs[job] = self._ray.put(shipped)
    return self._jobs[job]

  def map(self, job, items, here=None):
    del here  # the actors build their own
    ray = self._ray
    if not self._actors:
      self._start()
    boxed = (self._job_ref(job),)  # in a tuple: Ray leaves it unresolved
    items = list(items)
    queue = collections.deque(range(len(items)))
    tries = collections.Counter()
    running = {}  # result ref -> (actor, item index)
    left = len(items)
    try:
      while left:
        while self._idle and queue:
          actor, i = self._idle.pop(), queue.popleft()
          running[actor.run.remote(boxed, items[i])] = actor, i
        if not running and not self._pings:
          raise ExecutorError("every Ray worker is gone (killed for good);"
                              " nothing can run the remaining items")
        [ref], _ = ray.wait([*running, *self._pings], num_returns=1)
        if ref in self._pings:
          self._answered(ref)
          continue
        actor, i = running.pop(ref)
        try:
          out = ray.get(ref)
        except ray.exceptions.RayTaskError as e:  # the item's own error
          if isinstance(e.cause, Exception):  # as the pool raises it
            raise e.cause from e
          raise
        except self._lost as e:
          self._ping(actor)  # back in the idle set once restarted
          tries[i] += 1
          if tries[i] <= self.retries:
            queue.appendleft(i)
            continue
          out = Failed(items[i], tries[i], _reason(e))
        else:
          self._idle.append(actor)
        left -= 1
        yield items[i], out
    finally:  # stopped early (Ctrl-C, an error): stop what still runs
      for actor, _ in running.values():
        ray.kill(actor, no_restart=False)
        self._ping(actor)

  def close(self):
    for actor in self._actors:
      self._ray.kill(actor, no_restart=True)
    self._actors, self._idle, self._pings, self._jobs = [], [], {}, {}
    self._policies = {}
    if self._owned:
      self._ray.shutdown()
      self._owned = False


def _reason(error: Exception) -> str:
  """A lost item's cause in a few words."""
  first = (str(error).splitlines() or [""])[0]
  return f"{type(error).__name__}: {first[:160]}"


# --------------------------------------------------------------------------
# Command lines
# --------------------------------------------------------------------------


def add_flags(parser) -> None:
  """--executor, --ray-address and --retries on an argparse parser."""
  parser.add_argument(
      "--executor", choices=EXECUTORS, default="pool",
      help="where episodes run: this machine's process pool of --workers,"
      " or Ray actors (one CPU each, --workers of them)")
  parser.add_argument(
      "--ray-address",
      help="with --executor ray: an existing cluster (host:port, auto);"
      " without it a local Ray instance of --workers CPUs")
  parser.add_argument(
      "--retries", type=int, default=2,
      help="with --executor ray: times an episode whose worker died (or"
      " whose node left) runs again before it is reported failed")


def create(name: str = "pool", workers: int = 1, address: str | None = None,
           retries: int = 2) -> Executor:
  """The executor a command line asked for (`add_flags`)."""
  if name not in EXECUTORS:
    raise ExecutorError(f"--executor {name}: use {' or '.join(EXECUTORS)}")
  if name == "pool":
    if address:
      raise ExecutorError("--ray-address needs --executor ray")
    return LocalPool(workers)
  return RayExecutor(workers, address, retries)


def from_args(args, workers: int) -> Executor:
  return create(args.executor, workers, args.ray_address, args.retries)
