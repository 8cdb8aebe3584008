"""``adnode train`` (one run or a seed sweep, serially or as Ray tasks) and ``adnode model``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _train_sweep_task(job: dict) -> tuple[list, dict[str, bytes]]:
    """One task of ``adnode train --seeds``: ``train_kinds`` for one seed and one kind (with
    the requested kinds that build on its Phase 1 model, which need it in the same call) into
    a temp dir; returns the records and the written files ({path relative to the seed's
    directory: bytes}), which the driver writes (docs/architecture.md: the driver is the only
    writer)."""
    import tempfile

    from adnode_ros.training.workflow import set_threads, train_kinds

    set_threads(job["threads"])
    with tempfile.TemporaryDirectory(prefix="adnode_train_") as tmp:
        records = train_kinds(job["robot"], job["kinds"], job["data"], tmp, seed=job["seed"],
                              progress=job["progress"], **job["options"])
        files = {str(f.relative_to(tmp)): f.read_bytes()
                 for f in sorted(Path(tmp).rglob("*")) if f.is_file()}
    return records, files


def _cmd_train(args: argparse.Namespace) -> int:
    import os

    from adnode_ros.training.train import PHASE1_OF
    from adnode_ros.training.workflow import set_threads, train_kinds

    set_threads(args.threads)
    out = Path(args.out or f"models/{args.robot}")
    options = dict(profile=args.profile, val_fraction=args.val_fraction, device=args.device,
                   state_topic=args.state_topic, env_topic=args.env_topic,
                   latent_decoding=args.latent_decoding, split_seed=args.split_seed)
    header = "| kind | train windows | epochs | time (s) | val position RMSE @H (m) |"
    if args.seeds is None:
        if args.ray is not None:
            raise ValueError("--ray runs a --seeds sweep: give --seeds")
        records = train_kinds(args.robot, args.model, args.data, out, seed=args.seed,
                              **options)
        print(header)
        print("|---|---|---|---|---|")
        for r in records:
            print(f"| {r.kind} | {r.train_windows} | {r.epochs} | {r.seconds:.0f} | "
                  f"{r.val_rmse_position:.4f} |")
        return 0
    if len(set(args.seeds)) != len(args.seeds):
        raise ValueError(f"--seeds {' '.join(map(str, args.seeds))}: a seed repeats")
    from adnode_ros.dynamics import KINDS

    unknown = [k for k in args.model if k not in KINDS]
    if unknown:
        raise ValueError(f"unknown model kind(s) {unknown}; choose from {', '.join(KINDS)}")
    missing = [d for d in args.data if not Path(d).is_dir()]
    if missing:
        raise ValueError(f"--data: no bag folder {', '.join(missing)}")
    # one task per (seed, Phase 1 family): adnode_p2 / fixed_node train with adnode_p1,
    # mlp_p2 with mlp_p1, so a dependant reuses the state net trained in its own call
    families: dict[str, list[str]] = {}
    for kind in dict.fromkeys(args.model):
        families.setdefault(PHASE1_OF.get(kind, (kind,))[0], []).append(kind)
    data = [str(Path(d).resolve()) for d in args.data]   # the same paths on every node
    jobs = [{"robot": args.robot, "kinds": kinds, "data": data, "seed": seed,
             "threads": args.threads, "progress": args.ray is None, "options": options}
            for seed in args.seeds for kinds in families.values()]
    try:
        if args.ray is None:
            finished = ((i, _train_sweep_task(job)) for i, job in enumerate(jobs))
        else:
            from adnode_ros.cluster import map_unordered

            finished = map_unordered(_train_sweep_task, jobs, args.ray or None,
                                     num_cpus=max(args.threads, 1), desc=f"train {args.robot}")
        print(f"| seed {header}")
        print("|---|---|---|---|---|---|", flush=True)
        for i, (records, files) in finished:
            seed_dir = out / f"seed{jobs[i]['seed']}"
            for name, content in files.items():   # temp name + rename, as save_model does
                target = seed_dir / name
                target.parent.mkdir(parents=True, exist_ok=True)
                target.with_name(target.name + ".tmp").write_bytes(content)
                os.replace(target.with_name(target.name + ".tmp"), target)
            for r in records:
                print(f"| {jobs[i]['seed']} | {r.kind} | {r.train_windows} | {r.epochs} | "
                      f"{r.seconds:.0f} | {r.val_rmse_position:.4f} |", flush=True)
    except RuntimeError as err:   # Ray missing or unreachable, a task failed (TaskFailed)
        if args.ray is None:
            raise
        index, cause = getattr(err, "index", None), getattr(err, "cause", None)
        if index is not None and cause is not None:   # the variant and its own error
            err = f"seed {jobs[index]['seed']} {' '.join(jobs[index]['kinds'])}: " \
                  f"{type(cause).__name__}: {cause}"
        print(f"adnode train: error: {err}", file=sys.stderr)
        return 1
    return 0


def _cmd_model_decoding(args: argparse.Namespace) -> int:
    from adnode_ros.dynamics import save_with_decoding

    out = save_with_decoding(args.checkpoint, args.decoding, args.out or args.checkpoint)
    print(f"wrote {out} (latent decoding {args.decoding})")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """``train`` and ``model decoding``."""
    p = sub.add_parser("train", help="train model kinds on bags into checkpoints")
    p.add_argument("robot", choices=["diffdrive", "quadrotor", "msd", "sphero"])
    p.add_argument("--model", nargs="+", required=True,
                   help="kinds: mlp_p1 mlp_p2 cadm meta fixed_node adnode_p1 adnode_p2")
    p.add_argument("--data", nargs="+", required=True, help="training bag folder(s)")
    p.add_argument("--out", help="checkpoint root (default models/<robot>)")
    p.add_argument("--profile", choices=["full", "quick"], default="full")
    seeds = p.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=int, default=0)
    seeds.add_argument("--seeds", type=int, nargs="+", metavar="K",
                       help="a sweep: train every kind once per seed K into <out>/seed<K>/<kind> "
                            "(a kind with the requested kinds built on its Phase 1 model, "
                            "adnode_p2 / fixed_node on adnode_p1, mlp_p2 on mlp_p1, in one "
                            "task), serially or with --ray as Ray tasks")
    p.add_argument("--val-fraction", type=float, default=0.2)
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.add_argument("--threads", type=int, default=0, help="torch threads (0 = default)")
    p.add_argument("--state-topic", default="/sim/ground_truth",
                   help="state topic (/robot/odom for camera-pipeline or hardware bags)")
    p.add_argument("--env-topic", default="/sim/env_factors", help="privileged factors topic")
    p.add_argument("--split-seed", type=int, default=None,
                   help="seed of the validation split (default: --seed)")
    p.add_argument("--latent-decoding", choices=["raw", "nearest"], default=None,
                   help="adnode_p2 / mlp_p2: latent returned to the planner — nearest = the "
                        "nearest training latent g(e) (default), raw = h's output (the paper)")
    p.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help="with --seeds: run the variants as Ray tasks, on a local Ray (no "
                        "ADDRESS) or on the cluster whose head is ADDRESS (HOST:PORT of `ray "
                        "start --head`); the bags must be at the same paths on every node, "
                        "checkpoints come back to this process, which writes them")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("model", help="inspect or re-save checkpoints")
    model_sub = p.add_subparsers(dest="model_command", required=True)
    q = model_sub.add_parser("decoding", help="save a checkpoint with another latent decoding "
                             "(adnode_p2 / mlp_p2: raw = h's output, nearest = the nearest "
                             "training latent)")
    q.add_argument("checkpoint", help="checkpoint directory")
    q.add_argument("decoding", choices=["raw", "nearest"])
    q.add_argument("--out", help="directory of the copy (default: in place)")
    q.set_defaults(func=_cmd_model_decoding)
