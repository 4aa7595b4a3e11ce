"""Trains the pose models: the full UIP network and its two ablations, one after the other.

    python -m train.train --config train/configs/full.py [--key=value ...]
    torchrun --nproc_per_node=N [--nnodes=M --rdzv-endpoint=HOST:PORT] -m train.train --config ...

Settings: the TrainConfig dataclass below (every default commented), then the config
file (top-level assignments of its field names), then `--key=value`; unknown keys and
values of the wrong type are rejected. Each model trains into
`train/runs/<name>/<model>/`: `ckpt.pt` (latest, resumed from automatically), `best.pt`
(lowest validation loss), `log.jsonl` and `wall_time.json`. Every checkpoint holds the
resolved config, the model args, the git SHA, the step and the best validation loss.
Validation clips are carved out of the *train* split; the test split is never read here.

Under torchrun (WORLD_SIZE > 1) the same command trains with DistributedDataParallel:
`batch_size` is the global batch, each rank builds its share of the very windows one
process would draw (shards.WindowSampler), gradients are averaged over ranks (gloo on
CPU, NCCL on CUDA), validation windows are split over ranks, and rank 0 alone writes
checkpoints (atomically) and logs. After a crash of any rank, rerunning the command (or
torchrun's `--max-restarts`) resumes every rank from the last `ckpt.pt`, the window
sampler's random state included.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import time
from contextlib import nullcontext
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch.nn.parallel import DistributedDataParallel

from train.model import ModelConfig, ModelKind, UIPModel, effective_args, perturbed_truth, pose_losses, warm_start
from train.smoothing import select as select_pose_smoothing
from train.shards import (EVAL_KEYS, HeadingAugment, WindowSampler, fixed_windows, load_split, split_train_val,
                          to_batch)

REPO = Path(__file__).resolve().parents[1]


@dataclass
class TrainConfig:
    # --- run -------------------------------------------------------------------------------
    name: str = "full"  # run directory train/runs/<name>/<model>/
    models: str = "uip,imu_only,no_gcn"  # comma-separated ModelKind values, trained in this order
    data_dir: str = "train/data/train"  # the train split's shards; validation is carved out of it
    out_dir: str = "train/runs"
    seed: int = 1337  # model init and window sampling
    device: str = "auto"  # "auto": CUDA when present, else CPU; "cuda", "cpu" (under torchrun: cuda:LOCAL_RANK)
    bf16: bool = True  # on CUDA: forward and loss under bf16 autocast (weights and Adam stay float32); CPU: float32
    init_from: str = ""  # a checkpoint (usually IMU only's best.pt) each model starts from (model.warm_start);
    # "": random init. Read only when the run has no ckpt.pt yet
    new_lr_scale: float = 1.0  # learning-rate factor of the tensors init_from does not hold (UIP's DA-GCN)
    pose_smoothing_vs: str = ""  # a kind: after training, each model's output low-pass is chosen on the validation
    # clips against that kind's accuracy (train/smoothing.py); "": none
    then: str = ""  # a config file trained after this one (its own settings only): e.g. stage 2 after stage 1
    threads: int = 1  # CPU threads for torch. 1: on the shared 2-core machine 2 OpenMP threads ran
    # 10-20x slower per step than 1 when other jobs were busy (spin-waiting); try 2 on an idle one
    # --- data ------------------------------------------------------------------------------
    val_fraction: float = 0.05  # of the train split's source clips
    seq_len: int = 120  # frames per training window (2 s); LSTMs start from zero state in each
    batch_size: int = 32  # windows per step (paper: 256 sequences, on a GPU)
    drop_node_prob: float = 0.1  # chance a window loses one limb node's distances (robustness)
    heading_prob: float = 0.0  # chance a window's nodes report wrong headings (shards.HeadingAugment)
    balance_contents: bool = False  # cap each content's share of the windows at the median content's (shards.content_shares)
    heading_offset_deg: float = 15.0  # ... each node off by up to this much (calibration error)
    heading_rate_deg_s: float = 0.5  # ... and drifting by up to this much (6-axis filters do)
    # --- optimisation ----------------------------------------------------------------------
    epochs: int = 12  # an epoch is steps_per_epoch steps
    steps_per_epoch: int = 0  # 0: train frames / (batch_size * seq_len), i.e. each frame once on average
    lr: float = 1e-3  # Adam (paper: 1e-3)
    lr_decay: float = 0.33  # multiplied in every lr_decay_epochs epochs (paper: 0.33 every 20 epochs)
    lr_decay_epochs: int = 5  # scaled to this budget's shorter runs
    grad_clip: float = 1.0  # max global gradient norm
    time_budget_min: float = 0.0  # per model; 0: no limit. After fit_after_steps steps the epoch
    # length is shrunk (schedule shape kept) so the run ends within it; a hard stop backs this up
    fit_after_steps: int = 20  # steps timed before fitting the epochs into time_budget_min
    eval_interval: int = 0  # steps between validations; 0: once per epoch
    eval_windows: int = 128  # validation windows at most (deterministic)
    best_by_val: bool = True  # best.pt: the lowest validation loss; False: the last validated step
    log_interval: int = 25  # steps between progress lines
    # --- model (train.model.ModelConfig) ---------------------------------------------------
    hidden: int = 256  # LSTM width (reference: 256)
    layers: int = 2  # LSTM layers (reference: 2)
    dropout: float = 0.4  # (reference: 0.4)
    gcn_hidden: int = 64
    gcn_blocks: int = 2
    gcn_prior: bool = False  # the GCN corrects the LSTM's position estimate (model.DAGCN)
    corr_smoothing: float = 0.0  # gcn_prior: causal low-pass factor on that correction (model.CausalSmoother)
    corr_window: int = 30  # ... frames it spans
    decoder_distances: bool = True  # UIP's decoder also reads the distances
    geo_steps: int = 0  # UIP: multilateration steps from the LSTM's estimate, the GCN's prior (model.Multilateration)
    geo_prior_weight: float = 0.3  # ... the estimate's initial weight against the distances
    gate_window: int = 15  # frames of past |a| for the fusion gate
    acc_low: float = 2.0  # m/s^2: at or below, UIP's leaf positions come from the distance branch only (Eq. 8)
    acc_high: float = 8.0  # m/s^2: at or above, from the LSTM only
    limb_ik: float = 0.0  # weight of the closed-form hips and shoulders from the leaf positions (model.AnalyticLimbs);
    # no weights and not in any loss, so it changes what a model outputs, not how it trains
    # --- loss ------------------------------------------------------------------------------
    dist_lambda: float = 0.01  # lambda of the distance-aware loss (paper Eq. 9)
    pos_l2: float = 0.0  # extra L2 on the branch positions; 0 = the paper's Eq. 9 alone
    w_pos: float = 1.0  # sensor positions (both branches)
    decoder_truth_prob: float = 0.0  # fraction of windows whose decoder reads perturbed true positions (model.perturbed_truth)
    decoder_truth_noise: float = 0.15  # ... their noise's standard deviation at most, input distance units
    w_rot: float = 1.0  # L2 on reduced-joint rotation matrices
    w_contact: float = 1.0  # BCE on foot contact
    w_vel: float = 1.0  # accumulated root velocity loss


MODEL_FIELDS = {f.name for f in dataclasses.fields(ModelConfig)}


def parse_config(argv: list[str]) -> TrainConfig:
    """TrainConfig from `--config FILE` / `--config=FILE` and `--key=value` arguments."""
    cfg = TrainConfig()
    types = {f.name: f.type for f in dataclasses.fields(TrainConfig)}

    def put(key, value, where):
        if key not in types:
            raise SystemExit(f"{where}: unknown config key {key!r} (known: {', '.join(types)})")
        want = {"str": str, "int": int, "float": float, "bool": bool}[types[key]]
        if isinstance(value, str) and want is not str:
            try:
                value = {"true": True, "false": False}[value.lower()] if want is bool else want(value)
            except (KeyError, ValueError):
                raise SystemExit(f"{where}: {key}={value!r} is not a {want.__name__}") from None
        if want is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, want) or (want is int and isinstance(value, bool)):
            raise SystemExit(f"{where}: {key}={value!r} is not a {want.__name__}")
        setattr(cfg, key, value)

    args = list(argv)
    while args:
        a = args.pop(0)
        if a == "--config" or a.startswith("--config="):
            path = a.split("=", 1)[1] if "=" in a else args.pop(0)
            scope: dict = {}
            exec(Path(path).read_text(), {}, scope)  # a config file is trusted code, like nanoGPT's
            for k, v in scope.items():
                if not k.startswith("_"):
                    put(k, v, path)
        elif a.startswith("--") and "=" in a:
            k, v = a[2:].split("=", 1)
            put(k, v, "command line")
        elif a.startswith("--") and args and not args[0].startswith("--"):
            put(a[2:], args.pop(0), "command line")  # --key value
        else:
            raise SystemExit(f"unexpected argument {a!r}: use --config FILE and --key=value (or --key value)")
    for m in cfg.models.split(",") + ([cfg.pose_smoothing_vs] if cfg.pose_smoothing_vs else []):
        ModelKind(m)  # raises on an unknown model kind
    return cfg


def model_config(cfg: TrainConfig, kind: str) -> ModelConfig:
    return ModelConfig(kind=kind, **{k: getattr(cfg, k) for k in MODEL_FIELDS if hasattr(cfg, k) and k != "kind"})


def git_sha() -> str | None:
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO, capture_output=True,
                               text=True).stdout.strip()
        return sha + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return None


def total_loss(terms: dict[str, torch.Tensor], cfg: TrainConfig) -> torch.Tensor:
    return cfg.w_pos * terms["pos"] + cfg.w_rot * terms["rot"] + cfg.w_contact * terms["contact"] + cfg.w_vel * terms["vel"]


@dataclass(frozen=True)
class Ranks:
    """This process's place among the torchrun workers (rank 0 of 1 without torchrun)."""
    rank: int = 0
    world: int = 1
    local_rank: int = 0

    @property
    def main(self) -> bool:  # the one that writes checkpoints, logs and prints
        return self.rank == 0

    def mean(self, values: dict[str, float], device) -> dict[str, float]:
        """Mean over ranks of each value (one all-reduce); as is with one process."""
        if self.world == 1:
            return values
        t = torch.tensor(list(values.values()), dtype=torch.float64, device=device)
        dist.all_reduce(t)
        return dict(zip(values, (t / self.world).tolist()))

    def agree(self, value: float, device) -> float:
        """Rank 0's value on every rank: decisions taken from wall time must be the same everywhere."""
        if self.world == 1:
            return value
        t = torch.tensor([value], dtype=torch.float64, device=device)
        dist.broadcast(t, 0)
        return float(t.item())


def init_ranks(cfg: TrainConfig) -> tuple[Ranks, torch.device]:
    """Joins the torchrun process group (env:// rendezvous) when WORLD_SIZE > 1."""
    cuda = cfg.device.startswith("cuda") or (cfg.device == "auto" and torch.cuda.is_available())
    world = int(os.environ.get("WORLD_SIZE", "1"))
    ranks = Ranks(int(os.environ.get("RANK", "0")), world, int(os.environ.get("LOCAL_RANK", "0")))
    if world > 1 and not dist.is_initialized():
        if cuda:
            torch.cuda.set_device(ranks.local_rank)
        # The rendezvous store's keys carry the restart count: after torchrun's
        # --max-restarts restarted the workers, the agent's store still held the dead
        # workers' gloo addresses, and the new ranks tried to connect to them.
        agent = os.environ.get("TORCHELASTIC_USE_AGENT_STORE") == "True"
        store = dist.TCPStore(os.environ["MASTER_ADDR"], int(os.environ["MASTER_PORT"]), world,
                              is_master=ranks.rank == 0 and not agent)
        attempt = os.environ.get("TORCHELASTIC_RESTART_COUNT", "0")
        dist.init_process_group("nccl" if cuda else "gloo", store=dist.PrefixStore(f"uip/attempt-{attempt}", store),
                                rank=ranks.rank, world_size=world)
    if cuda and world > 1:
        device = torch.device(f"cuda:{ranks.local_rank}")  # one GPU per rank
    else:
        device = torch.device(("cuda" if cuda else "cpu") if cfg.device == "auto" else cfg.device)
    return ranks, device


@torch.no_grad()
def validate(model: UIPModel, batches: list[dict], cfg: TrainConfig, ranks: Ranks = Ranks(), amp=nullcontext) -> dict[str, float]:
    """Mean loss terms over `batches`; under torchrun each rank takes every world-th batch."""
    model.eval()
    sums: dict[str, float] = {}
    for batch in batches[ranks.rank::ranks.world]:
        with amp():
            out, _ = model(batch["model_input"])
            terms = pose_losses(out, batch, cfg.dist_lambda, cfg.pos_l2)
            terms["loss"] = total_loss(terms, cfg)
        for k, v in terms.items():
            sums[k] = sums.get(k, 0.0) + float(v) / len(batches)
    model.train()
    if ranks.world > 1:
        t = torch.tensor([sums.get(k, 0.0) for k in VAL_TERMS], dtype=torch.float64, device=batches[0]["model_input"].device)
        dist.all_reduce(t)
        sums = dict(zip(VAL_TERMS, t.tolist()))
    return sums


VAL_TERMS = ("leaf_err", "pos", "rot", "contact", "vel", "loss")  # pose_losses' terms and their total


def train_one(cfg: TrainConfig, kind: str, train_clips, val_clips, device, ranks: Ranks = Ranks()) -> Path:
    """Trains (or resumes) one model; returns its run directory."""
    run_dir = repo_path(cfg.out_dir) / cfg.name / kind
    run_dir.mkdir(parents=True, exist_ok=True)
    say = print if ranks.main else (lambda *a, **k: None)
    torch.manual_seed(cfg.seed)
    margs = model_config(cfg, kind)
    model = UIPModel(margs).to(device)
    src = torch.load(repo_path(cfg.init_from), map_location=device, weights_only=False) if cfg.init_from else None
    new_names = {n for n, _ in model.named_parameters() if src is not None and n not in src["model"]}
    groups = [{"params": [q for n, q in model.named_parameters() if n not in new_names], "lr_scale": 1.0},
              {"params": [q for n, q in model.named_parameters() if n in new_names], "lr_scale": cfg.new_lr_scale}]
    opt = torch.optim.Adam([g for g in groups if g["params"]], lr=cfg.lr)
    step, best, elapsed = 0, math.inf, 0.0
    if (run_dir / "ckpt.pt").is_file():
        ck = torch.load(run_dir / "ckpt.pt", map_location=device, weights_only=False)
        if effective_args(ck["model_args"]) != effective_args(asdict(margs)):
            raise SystemExit(f"{run_dir}/ckpt.pt was trained with {ck['model_args']}, not {asdict(margs)}: use another --name")
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        step, best, elapsed = ck["step"], ck["best_val_loss"], ck["elapsed_s"]
        say(f"[{kind}] resuming from step {step} (best val {best:.4f})")
    elif src is not None:
        done = warm_start(model, src["model"])
        say(f"[{kind}] warm start from {cfg.init_from} (step {src['step']}, {src['model_args']['kind']}): "
              + ", ".join(f"{len(v)} {k}" for k, v in done.items()))
    # Dropout masks from here on depend on the seed, step and rank only, not on how many
    # tensors this model kind initialised: warm-started models of every kind then see the same ones.
    torch.manual_seed(cfg.seed + 1 + step + 1_000_003 * ranks.rank)
    heading = HeadingAugment(cfg.heading_prob, cfg.heading_offset_deg, cfg.heading_rate_deg_s)
    sampler = WindowSampler(train_clips, cfg.seq_len, cfg.batch_size, cfg.seed + step, cfg.drop_node_prob, device,
                            heading=heading, rank=ranks.rank, world=ranks.world, balance_contents=cfg.balance_contents)
    if step > 0 and "sampler_rng" in ck:  # the windows an uninterrupted run would have drawn next
        sampler.rng.bit_generator.state = ck["sampler_rng"]
    net = model if ranks.world == 1 else DistributedDataParallel(
        model, device_ids=[device.index] if device.type == "cuda" else None)
    amp = ((lambda: torch.autocast("cuda", dtype=torch.bfloat16)) if cfg.bf16 and device.type == "cuda" else nullcontext)
    steps_per_epoch = cfg.steps_per_epoch or max(1, sampler.frames // (cfg.batch_size * cfg.seq_len))
    fitted = False
    if step > 0:  # resumed: keep the epoch length the run was fitted to
        steps_per_epoch, fitted = ck["steps_per_epoch"], ck["fitted"]
    total_steps = cfg.epochs * steps_per_epoch
    eval_interval = cfg.eval_interval or steps_per_epoch
    val_batches = [to_batch(w, device) for w in _chunks(fixed_windows(val_clips, cfg.seq_len, cfg.eval_windows), cfg.batch_size)]
    if not val_batches:
        raise SystemExit(f"no validation clip has {cfg.seq_len} frames: lower seq_len or raise val_fraction")
    n_params = sum(p.numel() for p in model.parameters())
    say(f"[{kind}] {n_params:,} parameters, {sampler.frames:,} train frames in {len(sampler.clips)} clips "
        f"({len(sampler.short)} shorter than {cfg.seq_len} in {sampler.short_len}-frame windows, "
        f"{sampler.skipped} shorter skipped), {steps_per_epoch} steps/epoch, {total_steps} steps"
        + (f", {ranks.world} ranks of {cfg.batch_size // ranks.world} windows" if ranks.world > 1 else ""))

    def save(path: Path):
        if not ranks.main:
            return
        tmp = path.with_suffix(".tmp")  # a crash while writing leaves the last checkpoint whole
        torch.save({"model": model.state_dict(), "optimizer": opt.state_dict(), "model_args": asdict(margs),
                    "config": asdict(cfg), "git": git_sha(), "step": step, "best_val_loss": best, "elapsed_s": elapsed,
                    "steps_per_epoch": steps_per_epoch, "fitted": fitted, "n_params": n_params,
                    "sampler_rng": sampler.rng.bit_generator.state, "world_size": ranks.world}, tmp)
        os.replace(tmp, path)

    log = open(run_dir / "log.jsonl", "a") if ranks.main else open(os.devnull, "w")
    t_start, t_log, budget_s = time.time() - elapsed, time.time(), cfg.time_budget_min * 60
    t_here, step_here = time.time(), step  # this invocation, for the speed estimate
    model.train()
    while step < total_steps:
        if budget_s > 0 and not fitted and step - step_here == cfg.fit_after_steps:
            # Fit the schedule into the budget: the measured speed gives the steps that fit.
            rate = ranks.agree((time.time() - t_here) / cfg.fit_after_steps, device)  # s/step, rank 0's
            fit = step + int(0.97 * (budget_s - ranks.agree(elapsed, device)) / rate)
            if fit < total_steps:
                steps_per_epoch = max(1, fit // cfg.epochs)
                total_steps = cfg.epochs * steps_per_epoch
                eval_interval = cfg.eval_interval or steps_per_epoch
            fitted = True
            say(f"[{kind}] {rate:.3f} s/step: {cfg.epochs} epochs of {steps_per_epoch} steps "
                  f"({total_steps * rate / 60:.0f} min) fit the {cfg.time_budget_min} min budget")
        lr = cfg.lr * cfg.lr_decay ** ((step // steps_per_epoch) // cfg.lr_decay_epochs)
        for g in opt.param_groups:
            g["lr"] = lr * g["lr_scale"]
        batch = sampler.sample()
        with amp():
            if cfg.decoder_truth_prob > 0:
                target = batch["leaf_pos_root"] / batch["normaliser_m"][..., None, None]
                out, _ = net(batch["model_input"], decoder_input=lambda est: perturbed_truth(
                    target, est, cfg.decoder_truth_prob, cfg.decoder_truth_noise))
            else:
                out, _ = net(batch["model_input"])
            terms = pose_losses(out, batch, cfg.dist_lambda, cfg.pos_l2)
            loss = total_loss(terms, cfg)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
        opt.step()
        step += 1
        elapsed = time.time() - t_start
        if step % cfg.log_interval == 0 or step == 1:
            ms = 1000 * (time.time() - t_log) / (cfg.log_interval if step > 1 else 1)
            t_log = time.time()
            eta = (total_steps - step) * ms / 1000 / 60
            # the global batch's loss: the mean of the ranks' equal shares
            terms_now = ranks.mean({"loss": loss.item(), **{k: v.item() for k, v in terms.items()}}, device)
            parts = " ".join(f"{k} {v:.4f}" for k, v in terms_now.items() if k != "loss")
            say(f"[{kind}] step {step}/{total_steps} epoch {step // steps_per_epoch} loss {terms_now['loss']:.4f} ({parts}) "
                f"lr {lr:.2e} {ms:.0f} ms/step eta {eta:.1f} min", flush=True)
            log.write(json.dumps({"step": step, **terms_now, "lr": lr, "elapsed_s": elapsed}) + "\n")
            log.flush()
        over_budget = budget_s > 0 and ranks.agree(float(elapsed > budget_s), device) > 0
        if step % eval_interval == 0 or step == total_steps or over_budget:
            val = validate(model, val_batches, cfg, ranks, amp)
            if val["loss"] < best or not cfg.best_by_val:
                best = val["loss"]
                save(run_dir / "best.pt")
            save(run_dir / "ckpt.pt")
            say(f"[{kind}] step {step} val " + " ".join(f"{k} {v:.4f}" for k, v in val.items()) + f" (best {best:.4f})")
            log.write(json.dumps({"step": step, "val": val, "elapsed_s": elapsed}) + "\n")
            log.flush()
        if over_budget:
            say(f"[{kind}] time budget of {cfg.time_budget_min} min reached at step {step}: stopping")
            break
    log.close()
    if ranks.main:
        (run_dir / "wall_time.json").write_text(json.dumps({
            "model": kind, "wall_s": round(elapsed, 1), "steps": step, "s_per_step": round(elapsed / max(step, 1), 4),
            "device": str(device), "threads": torch.get_num_threads(), "ranks": ranks.world, "git": git_sha()}, indent=1))
    return run_dir


def repo_path(p: str) -> Path:
    """Relative paths in the config are relative to the repository root."""
    return Path(p) if Path(p).is_absolute() else REPO / p


def _chunks(items: list, n: int) -> list[list]:
    return [items[i:i + n] for i in range(0, len(items), n)]


def main(argv: list[str] | None = None) -> list[Path]:
    cfg = parse_config(sys.argv[1:] if argv is None else argv)
    ranks, device = init_ranks(cfg)
    say = print if ranks.main else (lambda *a, **k: None)
    torch.set_num_threads(cfg.threads)
    np.random.seed(cfg.seed)
    data_dir = repo_path(cfg.data_dir)
    clips = load_split(data_dir, EVAL_KEYS)  # the evaluation's keys too: the low-pass choice evaluates the validation clips
    train_clips, val_clips = split_train_val(clips, cfg.val_fraction, cfg.seed)
    say(f"{len(train_clips)} train / {len(val_clips)} validation clips from {data_dir} on {device}"
        + (f", rank 0 of {ranks.world}" if ranks.world > 1 else ""))
    t0 = time.time()
    runs = [train_one(cfg, kind, train_clips, val_clips, device, ranks) for kind in cfg.models.split(",")]
    if ranks.main:
        total = {"models": cfg.models, "wall_s": round(time.time() - t0, 1), "ranks": ranks.world,
                 "note": "this invocation (resumed runs count only their remaining part)"}
        (runs[0].parent / "wall_time.json").write_text(json.dumps(total, indent=1))
        say(f"done in {total['wall_s'] / 60:.1f} min: " + ", ".join(str(r) for r in runs))
        if cfg.pose_smoothing_vs:
            select_pose_smoothing(runs[0].parent, cfg.models.split(","), cfg.pose_smoothing_vs, val_clips)
    if ranks.world > 1:
        dist.barrier()  # the others wait for rank 0's files before a `then` stage reads them
    if cfg.then:
        say(f"then {cfg.then}")
        runs += main(["--config", str(repo_path(cfg.then))])
    return runs


if __name__ == "__main__":
    main()
    if dist.is_initialized():
        dist.destroy_process_group()
