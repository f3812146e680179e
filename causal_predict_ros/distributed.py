"""torchrun support shared by generation and training: rank and world size, gloo on loopback."""
from __future__ import annotations

import os


def init() -> tuple[int, int]:
    """(rank, world size): (0, 1) outside torchrun; under it, joins the gloo process group."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1
    import torch.distributed as dist
    os.environ.setdefault("GLOO_SOCKET_IFNAME", "lo")   # keep collective traffic on loopback
    if not dist.is_initialized():
        dist.init_process_group("gloo")
    return dist.get_rank(), dist.get_world_size()


def barrier() -> None:
    import torch.distributed as dist
    dist.barrier()


def shutdown(world: int) -> None:
    if world > 1:
        import torch.distributed as dist
        dist.destroy_process_group()
