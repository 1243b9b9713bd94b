"""Data-parallel training: DistributedDataParallel over NCCL (GPUs) or gloo (CPU).

Two ways in, one training function: `torchrun` starts the processes and sets RANK, WORLD_SIZE,
LOCAL_RANK, MASTER_ADDR and MASTER_PORT (launch_training joins that group), or `--devices N`
starts N local processes here (torch.multiprocessing, spawn, a free port on 127.0.0.1).
The config's batch_size is the GLOBAL batch: each of N ranks takes a contiguous share of B / N
samples of the same global batch (with the same per-sample noise, model/noise.py), so N ranks
compute what one process computes with batch B, up to float summation order. Rank 0 alone
writes the cache, checkpoints and log.jsonl and reports progress; every rank resumes from the
same checkpoint.
"""
from __future__ import annotations

import logging
import os
import socket
from datetime import timedelta
from typing import Any, Callable

import torch
import torch.distributed as dist
import torch.multiprocessing as mp
from torch.multiprocessing.spawn import ProcessException

from real2sim.errors import ConfigError, Real2SimError

TORCHRUN_VARS = ("RANK", "WORLD_SIZE", "LOCAL_RANK")
# rank 0 may build the data cache while the others wait in a barrier: allow for a long one
GROUP_TIMEOUT = timedelta(hours=2)


def choose_device(name: str) -> torch.device:
    """The device of cfg.device ("auto" | "cpu" | "cuda"); under a NCCL process group, this
    rank's GPU (cuda:LOCAL_RANK)."""
    if name not in ("auto", "cpu", "cuda"):
        raise ConfigError(f"device '{name}' is not valid; choose auto, cpu or cuda")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device 'cuda' requested but no CUDA GPU is visible; use auto or cpu")
    if dist.is_initialized():
        if dist.get_backend() == "nccl":
            return torch.device("cuda", torch.cuda.current_device())
        return torch.device("cpu")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def world_size() -> int:
    return dist.get_world_size() if dist.is_initialized() else 1


def rank() -> int:
    return dist.get_rank() if dist.is_initialized() else 0


def is_main() -> bool:
    """True on the rank that writes files and reports progress (the only one without DDP)."""
    return rank() == 0


def batch_share(batch_size: int) -> tuple[int, int]:
    """(offset, size): this rank's contiguous share of a global batch of batch_size samples."""
    return share_of(batch_size, world_size(), rank())


def share_of(batch_size: int, processes: int, index: int) -> tuple[int, int]:
    """(offset, size) of process `index` of `processes` in a global batch of batch_size."""
    if batch_size % processes:
        raise ConfigError(f"batch_size {batch_size} does not split evenly over {processes} "
                          f"processes; make it a multiple of {processes} (batch_size is the "
                          "global batch)")
    size = batch_size // processes
    return index * size, size


def data_parallel(module: torch.nn.Module) -> torch.nn.Module:
    """module wrapped in DistributedDataParallel when a process group runs, else module.
    Every parameter must get a gradient each step (DDP's default, the cheapest)."""
    if world_size() == 1:
        return module
    return torch.nn.parallel.DistributedDataParallel(module)


def mean_over_ranks(values: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Each 0-d tensor averaged over the ranks (the logged loss of the global batch)."""
    if world_size() == 1:
        return values
    stacked = torch.stack([v.detach().float() for v in values.values()])
    dist.all_reduce(stacked)
    return dict(zip(values, stacked / world_size()))


def any_rank(flag: bool, device: torch.device) -> bool:
    """True on every rank when `flag` is true on one (ranks must stop at the same step)."""
    if world_size() == 1:
        return flag
    t = torch.tensor([float(flag)], device=device)
    dist.all_reduce(t, op=dist.ReduceOp.MAX)
    return bool(t.item())


def main_first(make: Callable[[], Any]) -> Any:
    """make() on rank 0, then on the others once it is done (a cache rank 0 writes and the
    others then read)."""
    if is_main():
        result = make()
    if world_size() > 1:
        dist.barrier()
    return result if is_main() else make()


def barrier() -> None:
    if world_size() > 1:
        dist.barrier()


def backend_for(device_name: str) -> str:
    """NCCL when the run trains on GPUs, else gloo."""
    return "nccl" if choose_device(device_name).type == "cuda" else "gloo"


def torchrun_world() -> int:
    """WORLD_SIZE when this process was started by torchrun (RANK, WORLD_SIZE and LOCAL_RANK
    set), else 0."""
    if not all(v in os.environ for v in TORCHRUN_VARS):
        return 0
    return int(os.environ["WORLD_SIZE"])


def is_first_process() -> bool:
    """False in the processes torchrun started for ranks 1..N-1 (only rank 0 prints)."""
    return os.environ.get("RANK", "0") == "0"


def check_devices(devices: int, device_name: str, flag: str = "--devices") -> None:
    """ConfigError unless `devices` processes of one machine can run on device_name (flag
    names where the count came from)."""
    if devices < 1:
        raise ConfigError(f"{flag} {devices}: give 1 or more processes")
    if backend_for(device_name) == "nccl" and devices > torch.cuda.device_count():
        raise ConfigError(f"{flag} {devices} with NCCL but {torch.cuda.device_count()} "
                          "GPU(s) visible; use at most that many, or device = \"cpu\" (gloo)")


def launch_training(train_fn: Callable[..., Any], data_dir, cfg, out_dir, resume: bool,
                    progress: Callable[[dict], None] | None, devices: int = 1) -> Any:
    """train_fn(data_dir, cfg, out_dir, resume=..., progress=...) in one process, in the
    group torchrun started, or in `devices` spawned local processes; rank 0's result."""
    launched = torchrun_world()
    if launched and devices not in (1, launched):
        raise ConfigError(f"--devices {devices} but torchrun started {launched} processes; "
                          "leave --devices out under torchrun")
    if launched:
        check_devices(int(os.environ.get("LOCAL_WORLD_SIZE", launched)), cfg.device,
                      "torchrun --nproc_per_node")
    else:
        check_devices(devices, cfg.device)
    share_of(cfg.batch_size, launched or devices, 0)  # before any process group forms
    if launched:
        return run_in_group(train_fn, (data_dir, cfg, out_dir, resume), progress,
                            int(os.environ["LOCAL_RANK"]), init_method="env://")
    if devices == 1:
        return train_fn(data_dir, cfg, out_dir, resume=resume, progress=progress)
    return spawn_ranks(train_fn, (data_dir, cfg, out_dir, resume), progress, devices)


def run_in_group(train_fn, args: tuple, progress, local_rank: int, init_method: str,
                 rank_index: int | None = None, world: int | None = None) -> Any:
    """Join a process group (NCCL on this rank's GPU, or gloo), run train_fn with progress
    on rank 0 only, leave the group."""
    cfg = args[1]
    backend = backend_for(cfg.device)
    if backend == "nccl":
        torch.cuda.set_device(local_rank)
    extra = {} if rank_index is None else {"rank": rank_index, "world_size": world}
    dist.init_process_group(backend, init_method=init_method, timeout=GROUP_TIMEOUT, **extra)
    try:
        data_dir, cfg, out_dir, resume = args
        result = train_fn(data_dir, cfg, out_dir, resume=resume,
                          progress=progress if is_main() else None)
        barrier()  # rank 0's last checkpoint is written before any rank returns
        return result
    finally:
        dist.destroy_process_group()


def free_port() -> int:
    """A TCP port on 127.0.0.1 free right now (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def spawned_rank(index: int, world: int, port: int, train_fn, args: tuple, queue) -> None:
    """The body of one spawned process: progress records and rank 0's result go to the
    parent through `queue`; a Real2SimError goes there too so the parent can raise it."""
    def report(record: dict) -> None:
        queue.put(("progress", record))

    try:
        result = run_in_group(train_fn, args, report, index, f"tcp://127.0.0.1:{port}",
                              rank_index=index, world=world)
    except Real2SimError as exc:
        queue.put(("error", exc))
        raise
    if index == 0:
        queue.put(("result", result))


def spawn_ranks(train_fn, args: tuple, progress, devices: int) -> Any:
    """Run train_fn in `devices` spawned processes; relays rank 0's progress and returns its
    result; the first Real2SimError of any rank is raised here."""
    context = mp.get_context("spawn")
    queue = context.SimpleQueue()
    processes = mp.start_processes(spawned_rank, args=(devices, free_port(), train_fn, args,
                                                       queue),
                                   nprocs=devices, join=False, start_method="spawn")
    messages: dict[str, Any] = {}

    def relay() -> None:
        while not queue.empty():
            kind, payload = queue.get()
            if kind != "progress":
                messages.setdefault(kind, payload)  # the first error, rank 0's result
            elif progress is not None:
                progress(payload)

    spawn_log = logging.getLogger("torch.multiprocessing.spawn")
    level = spawn_log.level
    spawn_log.setLevel(logging.ERROR)  # its "Terminating process" line would follow ours
    try:
        while not processes.join(timeout=0.2):
            relay()
    except ProcessException:
        relay()
        if "error" in messages:
            raise messages["error"] from None
        raise
    finally:
        spawn_log.setLevel(level)
    relay()
    return messages["result"]
