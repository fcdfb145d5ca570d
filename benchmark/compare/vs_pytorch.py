#!/usr/bin/env python3
"""omrl beside PyTorch on the same workloads, on the same machine, in one run (issue 15).

The PyTorch programs are written from omrl's own specs of each workload (docs/anchors.md,
docs/dataset.md §2.2, docs/backbone.md §3.3, docs/protocols.md §4.2): the same networks,
losses, batch shapes and update order, not the authors' code. omrl's side is its own
`omrl bench … --json`. Both run with 2 threads. The output is a Markdown table of times and the
ratio PyTorch time / omrl time (> 1: omrl is faster); the rate of products each workload would
need for 1.5×; and the numerics: the MLP steps and SAC updates repeated in PyTorch from the
weights, batches and noise omrl writes (`omrl bench mlp|sac --out`), with the largest loss and
weight differences. The same data goes to vs-pytorch.json.

Usage: benchmark/compare/vs_pytorch.py --omrl target/release/omrl [--out DIR] [--quick]
Run it through scripts/compare-pytorch.sh, which builds omrl and makes the torch venv.
"""

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

THREADS = 2


def peak_rss_reset():
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass


def peak_rss_mib():
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def timed(step, warmup, reps):
    """Mean and fastest seconds of `step()` over `reps` calls after `warmup` untimed ones."""
    for _ in range(warmup):
        step()
    times = []
    for _ in range(reps):
        start = time.perf_counter()
        step()
        times.append(time.perf_counter() - start)
    return sum(times) / len(times), min(times)


def mlp(widths, out_act=None):
    layers = []
    for i, (a, b) in enumerate(zip(widths[:-1], widths[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(widths) - 2:
            layers.append(nn.ReLU())
    if out_act is not None:
        layers.append(out_act)
    return nn.Sequential(*layers)


# ---- Dense layers (docs/anchors.md §Dense layers) ------------------------------------------------

def mlp_step(widths, batch, reps):
    torch.manual_seed(0)
    net = mlp(widths)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    x = torch.rand(batch, widths[0]) * 2 - 1
    y = torch.rand(batch, widths[-1]) * 2 - 1

    def step():
        loss = F.mse_loss(net(x), y)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    return timed(step, 2, reps)


def mlp_numerics(omrl, steps=3):
    """The MLP steps' numbers on both sides: omrl writes its batch, target, initial weights, losses
    and trained weights (`omrl bench mlp --out`); PyTorch repeats the same Adam steps from the same
    weights and batch. Per workload: the largest relative difference of a step's loss, and the
    largest difference of a trained weight in units of the learning rate (Adam moves a weight by
    about lr per step, so 0.01 means a hundredth of one step)."""
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([omrl, "bench", "mlp", "--steps", str(steps), "--out", tmp, "--json"], check=True,
                       capture_output=True, env={**os.environ, "RAYON_NUM_THREADS": str(THREADS)})
        for name in ("A", "B"):
            d = os.path.join(tmp, f"mlp-{name}")
            with open(os.path.join(d, "trace.json")) as f:
                trace = json.load(f)
            widths, batch, adam = trace["widths"], trace["batch"], trace["adam"]
            net = mlp(widths)
            set_linears(net, d, "initial")
            x, y = load_f32(d, "x.f32", [batch, widths[0]]), load_f32(d, "y.f32", [batch, widths[-1]])
            opt = torch.optim.Adam(net.parameters(), lr=adam["lr"], betas=(adam["beta_1"], adam["beta_2"]),
                                   eps=adam["epsilon"])
            losses = []
            for _ in range(steps):
                loss = F.mse_loss(net(x), y)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                losses.append(loss.item())
            loss_rel = max(abs(p - o) / abs(o) for p, o in zip(losses, trace["losses"]))
            weight_gap = linears_gap(net, d, "trained")
            out.append({"workload": f"MLP train step {name}", "steps": steps, "loss_max_rel_diff": loss_rel,
                        "weight_max_abs_diff": weight_gap, "weight_max_abs_diff_in_lr": weight_gap / adam["lr"]})
    return out


# ---- SAC behaviour update (docs/dataset.md §2.2) --------------------------------------------------

class Actor(nn.Module):
    def __init__(self, obs, act, hidden, depth, log_std_bounds=(-5.0, 2.0)):
        super().__init__()
        self.trunk = mlp([obs] + [hidden] * depth + [2 * act])
        self.lo, self.hi = log_std_bounds

    def forward(self, o):
        mu, log_std = self.trunk(o).chunk(2, dim=-1)
        log_std = self.lo + 0.5 * (self.hi - self.lo) * (torch.tanh(log_std) + 1)
        return mu, log_std.exp()


def squashed_sample(mu, std, eps):
    u = mu + std * eps
    a = torch.tanh(u)
    logp = (-0.5 * ((u - mu) / std) ** 2 - std.log() - 0.5 * math.log(2 * math.pi)).sum(-1, keepdim=True)
    # pytorch_sac's TanhTransform log-det: 2·(log 2 − u − softplus(−2u)).
    logp = logp - (2 * (math.log(2) - u - F.softplus(-2 * u))).sum(-1, keepdim=True)
    return a, logp


class Twin(nn.Module):
    def __init__(self, inp, hidden, depth):
        super().__init__()
        self.q1 = mlp([inp] + [hidden] * depth + [1])
        self.q2 = mlp([inp] + [hidden] * depth + [1])

    def forward(self, x):
        return self.q1(x), self.q2(x)


# The SAC settings of the `paper` and `fast` profiles (docs/dataset.md §2.2) but for the sizes.
SAC = {"actor_lr": 1e-4, "critic_lr": 1e-4, "alpha_lr": 1e-4, "adam_betas": (0.9, 0.999), "discount": 0.99,
       "critic_tau": 0.005, "critic_target_update_frequency": 2, "actor_update_frequency": 1,
       "log_std_bounds": (-5.0, 2.0)}


class Sac:
    """pytorch_sac's agent at `cfg`; `update` takes the minibatch and both noises, so that it can
    repeat omrl's updates draw for draw."""

    def __init__(self, cfg, hidden, depth, obs, act, log_alpha, eps=1e-8):
        self.cfg, self.act = cfg, act
        self.actor, self.critic = Actor(obs, act, hidden, depth, cfg["log_std_bounds"]), Twin(obs + act, hidden, depth)
        self.target = Twin(obs + act, hidden, depth)
        self.target.load_state_dict(self.critic.state_dict())
        self.log_alpha = torch.tensor(log_alpha, requires_grad=True)
        betas = tuple(cfg["adam_betas"])
        self.opts = [torch.optim.Adam(p, lr=lr, betas=betas, eps=eps) for p, lr in
                     ((self.actor.parameters(), cfg["actor_lr"]), (self.critic.parameters(), cfg["critic_lr"]),
                      ([self.log_alpha], cfg["alpha_lr"]))]
        self.count = 0

    def update(self, o, a, r, o2, not_done, eps_target, eps_actor):
        """One update; returns (critic loss, actor loss or None)."""
        cfg = self.cfg
        with torch.no_grad():
            a2, logp2 = squashed_sample(*self.actor(o2), eps_target)
            t1, t2 = self.target(torch.cat([o2, a2], -1))
            y = r + not_done * cfg["discount"] * (torch.min(t1, t2) - self.log_alpha.exp() * logp2)
        q1, q2 = self.critic(torch.cat([o, a], -1))
        loss = F.mse_loss(q1, y) + F.mse_loss(q2, y)
        self.opts[1].zero_grad(set_to_none=True)
        loss.backward()
        self.opts[1].step()
        actor_loss = None
        if self.count % cfg["actor_update_frequency"] == 0:
            ap, logp = squashed_sample(*self.actor(o), eps_actor)
            for p in self.critic.parameters():
                p.requires_grad_(False)
            c1, c2 = self.critic(torch.cat([o, ap], -1))
            for p in self.critic.parameters():
                p.requires_grad_(True)
            actor_loss = (self.log_alpha.exp().detach() * logp - torch.min(c1, c2)).mean()
            self.opts[0].zero_grad(set_to_none=True)
            actor_loss.backward()
            self.opts[0].step()
            alpha_loss = (self.log_alpha.exp() * (-logp - (-self.act)).detach()).mean()
            self.opts[2].zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.opts[2].step()
        if self.count % cfg["critic_target_update_frequency"] == 0:
            with torch.no_grad():
                tau = cfg["critic_tau"]
                for p, q in zip(self.target.parameters(), self.critic.parameters()):
                    p.mul_(1 - tau).add_(tau * q)
        self.count += 1
        return loss.item(), None if actor_loss is None else actor_loss.item()


def sac_update(hidden, depth, batch, reps, obs=2, act=2):
    torch.manual_seed(0)
    agent = Sac(SAC, hidden, depth, obs, act, math.log(0.1))
    n = 2 * batch
    buf = [torch.rand(n, d) * 2 - 1 for d in (obs, act, 1, obs)]
    not_done = torch.ones(n, 1)

    def step():
        idx = torch.randint(0, n, (batch,))
        o, a, r, o2 = (t[idx] for t in buf)
        agent.update(o, a, r, o2, not_done[idx], torch.randn(batch, act), torch.randn(batch, act))

    return timed(step, 2, reps)


def load_f32(d, file, shape):
    return torch.from_file(os.path.join(d, file), size=math.prod(shape), dtype=torch.float32).reshape(shape)


def set_linears(net, d, prefix):
    """Copies omrl's `<prefix>-w<i>.f32` (`[input, output]`) and `-b<i>.f32` into `net`'s linears."""
    with torch.no_grad():
        for i, lin in enumerate(m for m in net if isinstance(m, nn.Linear)):
            lin.weight.copy_(load_f32(d, f"{prefix}-w{i}.f32", [lin.in_features, lin.out_features]).t())
            lin.bias.copy_(load_f32(d, f"{prefix}-b{i}.f32", [lin.out_features]))


def linears_gap(net, d, prefix):
    """The largest absolute difference between `net`'s linears and omrl's `<prefix>-…` files."""
    gap = 0.0
    with torch.no_grad():
        for i, lin in enumerate(m for m in net if isinstance(m, nn.Linear)):
            w = load_f32(d, f"{prefix}-w{i}.f32", [lin.in_features, lin.out_features]).t()
            b = load_f32(d, f"{prefix}-b{i}.f32", [lin.out_features])
            gap = max(gap, (lin.weight - w).abs().max().item(), (lin.bias - b).abs().max().item())
    return gap


def sac_numerics(omrl, steps=3):
    """The SAC updates' numbers on both sides: omrl writes its networks before and after, and each
    update's minibatch, noise and logged losses (`omrl bench sac --out`); PyTorch repeats the same
    updates from the same weights with the same draws. Per profile: the largest relative difference
    of a logged loss, and the largest difference of a trained weight in units of the smallest
    learning rate."""
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([omrl, "bench", "sac", "--profile", "paper", "--profile", "fast", "--iters", str(steps),
                        "--out", tmp, "--json"], check=True, capture_output=True,
                       env={**os.environ, "RAYON_NUM_THREADS": str(THREADS)})
        for prof in ("paper", "fast"):
            d = os.path.join(tmp, f"sac-{prof}")
            with open(os.path.join(d, "trace.json")) as f:
                trace = json.load(f)
            cfg, o_dim, a_dim = trace["sac"], trace["obs_dim"], trace["action_dim"]
            agent = Sac(cfg, cfg["hidden_dim"], cfg["hidden_depth"], o_dim, a_dim, trace["log_alpha"],
                        trace["adam_epsilon"])
            set_linears(agent.actor.trunk, d, "initial-actor")
            for i, (q, t) in enumerate(((agent.critic.q1, agent.target.q1), (agent.critic.q2, agent.target.q2))):
                set_linears(q, d, f"initial-q{i + 1}")
                set_linears(t, d, f"initial-q{i + 1}-target")
            n, b = trace["steps"], cfg["batch_size"]
            batch = [load_f32(d, f, [n, b, w]) for f, w in (("obs.f32", o_dim), ("actions.f32", a_dim),
                                                            ("rewards.f32", 1), ("next-obs.f32", o_dim),
                                                            ("not-done.f32", 1), ("target-noise.f32", a_dim))]
            actor_updates = sum(u["actor_updated"] for u in trace["updates"])
            actor_noise, k = load_f32(d, "actor-noise.f32", [actor_updates, b, a_dim]), 0
            rel = 0.0
            for s, logged in enumerate(trace["updates"]):
                eps_actor = None
                if logged["actor_updated"]:
                    eps_actor, k = actor_noise[k], k + 1
                critic, actor = agent.update(*(x[s] for x in batch), eps_actor)
                rel = max(rel, abs(critic - logged["critic_loss"]) / abs(logged["critic_loss"]))
                if actor is not None:
                    rel = max(rel, abs(actor - logged["actor_loss"]) / abs(logged["actor_loss"]))
            gap = max([linears_gap(agent.actor.trunk, d, "trained-actor")]
                      + [linears_gap(net, d, f"trained-q{i + 1}{suffix}")
                         for i, pair in enumerate(((agent.critic.q1, agent.target.q1),
                                                   (agent.critic.q2, agent.target.q2)))
                         for net, suffix in zip(pair, ("", "-target"))])
            alpha_gap = abs(agent.log_alpha.exp().item() - trace["updates"][-1]["alpha"])
            lr = min(cfg["actor_lr"], cfg["critic_lr"])
            out.append({"workload": f"SAC update `{prof}`", "steps": n, "loss_max_rel_diff": rel,
                        "weight_max_abs_diff": gap, "weight_max_abs_diff_in_lr": gap / lr,
                        "alpha_abs_diff": alpha_gap})
    return out


# ---- The CSRO training step (docs/backbone.md §3.3) ----------------------------------------------

def csro_step(obs, act, n_ctx, brac, club_weight, reps, t=16, b=256, latent=20, net=256, enc=200,
              layers=3, reward_scale=100.0, discount=0.9):
    torch.manual_seed(0)
    width = obs + act + 1
    encoder = mlp([width] + [enc] * layers + [latent], nn.Tanh())
    club = mlp([obs + act] + [enc] * layers + [2 * latent], nn.Tanh())
    q = Twin(obs + act + latent, net, layers)
    v, v_bar = mlp([obs + latent] + [net] * layers + [1]), mlp([obs + latent] + [net] * layers + [1])
    v_bar.load_state_dict(v.state_dict())
    policy = mlp([obs + latent] + [net] * layers + [2 * act])
    dual = mlp([obs + act + latent] + [net] * layers + [1])
    adam = lambda m, lr: torch.optim.Adam(m.parameters(), lr=lr)
    o_enc, o_club, o_q, o_v, o_pi, o_c = (adam(encoder, 3e-4), adam(club, 3e-4), adam(q, 3e-4),
                                          adam(v, 3e-4), adam(policy, 3e-4), adam(dual, 1e-4))
    alpha_raw = [50.0]
    rows = 20_000
    data = [torch.rand(30, rows, d) * 2 - 1 for d in (obs, act, 1, obs)]

    def sample(tasks, per):
        idx = torch.randint(0, rows, (len(tasks), per))
        tix = torch.tensor(tasks)[:, None].expand(-1, per)
        return [x[tix, idx].reshape(len(tasks) * per, -1) for x in data]

    def pi(s_z):
        mu, raw = policy(s_z).chunk(2, -1)
        log_std = raw.clamp(-20, 0)
        std = log_std.exp()
        u = mu + std * torch.randn_like(mu)
        a = torch.tanh(u)
        logp = (-0.5 * ((u - mu) / std) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
                - torch.log(1 - a ** 2 + 1e-6)).sum(-1, keepdim=True)
        return a, logp, mu, log_std

    def d_hat(s, ab, ap, z):
        return (-F.softplus(dual(torch.cat([s, ab, z], -1)))
                + torch.log(F.softplus(dual(torch.cat([s, ap, z], -1))) + 1e-8) + 1)

    def step():
        tasks = torch.randperm(30)[:t].tolist()
        s, a, r, s2 = sample(tasks, b)
        cs, ca, cr, _ = sample(tasks, n_ctx)
        ctx = torch.cat([cs, ca, cr], -1)
        e = encoder(ctx)
        z = e.reshape(t, n_ctx, latent).mean(1)
        zb = z.detach().repeat_interleave(b, 0)
        ap, logp, mu, log_std = pi(torch.cat([s, zb], -1))
        if brac:
            for k in range(3):
                sk, ak, apk = (s, a, ap) if k == 0 else (*sample(tasks, b)[:2], None)
                if apk is None:
                    apk = pi(torch.cat([sk, zb], -1))[0]
                apk = apk.detach()
                u = torch.rand(sk.shape[0], 1)
                a_int = apk + u * (ak - apk)
                c = dual(torch.cat([sk, a_int, zb], -1))
                penalty = 5.0 * (torch.clamp(torch.sqrt(1e-8 + c ** 2) - 1, min=0) ** 2).mean()
                c_loss = -d_hat(sk, ak, apk, zb).mean() + penalty
                o_c.zero_grad(set_to_none=True)
                c_loss.backward()
                o_c.step()
            for p in dual.parameters():
                p.requires_grad_(False)
            div = d_hat(s, a, ap, zb)
            for p in dual.parameters():
                p.requires_grad_(True)
        with torch.no_grad():
            target_v = v_bar(torch.cat([s2, zb], -1))
        sa = ctx[:, : obs + act]
        enc_loss = 0.0
        if club_weight > 0:
            m, var = club(sa).chunk(2, -1)
            var = F.softplus(var)
            nll = 10.0 * (((e.detach() - m) ** 2) / (2 * var) + 0.5 * torch.log(var)).mean()
            o_club.zero_grad(set_to_none=True)
            nll.backward()
            o_club.step()
            with torch.no_grad():
                m, var = club(sa).chunk(2, -1)
                var = F.softplus(var)
            m3, v3, e3 = (x.reshape(t, n_ctx, latent) for x in (m, var, e))
            positive = -(((e3 - m3) ** 2) / v3).mean()
            # mean_j (e_j − m_i)² = mean_j e_j² − 2 m_i mean_j e_j + m_i²: O(T·N·L).
            e_mean, e2_mean = e3.mean(1, keepdim=True), (e3 ** 2).mean(1, keepdim=True)
            negative = -((e2_mean - 2 * m3 * e_mean + m3 ** 2) / v3).mean()
            enc_loss = club_weight * (positive - negative)
        diff = ((z[:, None, :] - z[None, :, :]) ** 2).mean(-1)
        iu = torch.triu_indices(t, t, 1)
        neg = (1.0 / (diff[iu[0], iu[1]] + 0.1)).sum()
        enc_loss = enc_loss + 10.0 * (neg / (iu.shape[1] + 1e-3))
        q1, q2 = q(torch.cat([s, a, zb], -1))
        y = reward_scale * r + discount * target_v
        q_loss = F.mse_loss(q1, y) + F.mse_loss(q2, y)
        o_q.zero_grad(set_to_none=True)
        o_enc.zero_grad(set_to_none=True)
        (q_loss + enc_loss).backward()
        o_q.step()
        o_enc.step()
        for p in q.parameters():
            p.requires_grad_(False)
        n1, n2 = q(torch.cat([s, ap, zb], -1))
        for p in q.parameters():
            p.requires_grad_(True)
        q_new = torch.min(n1, n2)
        v_loss = F.mse_loss(v(torch.cat([s, zb], -1)), (q_new - logp).detach())
        pi_loss = (logp - q_new).mean() + 1e-3 * (mu ** 2).mean() + 1e-3 * (log_std ** 2).mean()
        if brac:
            pi_loss = pi_loss + min(max(alpha_raw[0], 0.0), 2000.0) * div.mean()
        o_v.zero_grad(set_to_none=True)
        o_pi.zero_grad(set_to_none=True)
        (v_loss + pi_loss).backward()
        o_v.step()
        with torch.no_grad():
            for p, pv in zip(v_bar.parameters(), v.parameters()):
                p.mul_(1 - 0.005).add_(0.005 * pv)
        o_pi.step()
        if brac:
            alpha_raw[0] += 1.0 * (div.mean().item() - 0.05)

    return timed(step, 2, reps)


# ---- One evaluation env step (docs/protocols.md §4.2) --------------------------------------------

def eval_steps(runs, latent=20, net=256, enc=200, layers=3, budget=400, horizon=20):
    """The online protocol on Point-Robot task 0: per step the policy's deterministic action on
    [s, z] and the env's step; after each trajectory z is the encoder's mean over the context."""
    torch.manual_seed(0)
    encoder = mlp([5] + [enc] * layers + [latent], nn.Tanh())
    policy = mlp([2 + latent] + [net] * layers + [4])
    goal = torch.tensor([math.cos(0.0), math.sin(0.0)])
    steps = 0

    @torch.no_grad()
    def run():
        nonlocal steps
        context, z = [], torch.zeros(latent)
        reported = 0
        while reported < budget:
            s = torch.zeros(2)
            for _ in range(horizon):
                mu = policy(torch.cat([s, z])[None])[0, :2]
                a = torch.tanh(mu)
                s2 = s + 0.1 * a.clamp(-1, 1)
                rew = -torch.linalg.norm(s2 - goal)
                context.append(torch.cat([s, a, rew[None]]))
                s = s2
                reported += 1
                steps += 1
            if reported >= horizon:
                z = encoder(torch.stack(context)).mean(0)

    run()
    steps = 0
    start = time.perf_counter()
    for _ in range(runs):
        run()
    return (time.perf_counter() - start) / steps, steps


# ---- Side by side ---------------------------------------------------------------------------------

def omrl_json(omrl, args):
    out = subprocess.run([omrl, "bench", *args, "--json"], check=True, capture_output=True, text=True,
                         env={**os.environ, "RAYON_NUM_THREADS": str(THREADS)})
    return json.loads(out.stdout)


def measure(torch_fn):
    peak_rss_reset()
    mean, fastest = torch_fn()
    return mean, fastest, peak_rss_mib()


def one_round(omrl, reps):
    """Every workload once on each side: rows of (name, shape, PyTorch s, omrl s, RSS, RSS, the
    products' FLOPs as omrl counts them, or None where the workload is not product-bound)."""
    rows = []
    mlp_omrl = {r["workload"]: r for r in omrl_json(omrl, ["mlp", "--steps", str(reps)])}
    for name, widths, batch in (("A", [40, 256, 256, 256, 1], 4096), ("B", [27, 200, 200, 200, 20], 16384)):
        mean, _, rss = measure(lambda: mlp_step(widths, batch, reps))
        o = mlp_omrl[name]
        rows.append((f"MLP train step {name}", f"{widths} @ {batch}", mean, o["ms_per_step"] / 1e3, rss,
                     o["peak_rss_mib"], o["gflops"] * o["ms_per_step"] * 1e6))
    sac_omrl = {r["profile"]: r for r in omrl_json(omrl, ["sac", "--profile", "paper", "--profile", "fast",
                                                          "--iters", str(reps)])}
    for prof, hidden, batch in (("paper", 1024, 1024), ("fast", 256, 256)):
        mean, _, rss = measure(lambda: sac_update(hidden, 2, batch, reps))
        o = sac_omrl[prof]
        rows.append((f"SAC update `{prof}`", f"{hidden}×2, batch {batch}", mean, o["ms_per_update"] / 1e3, rss,
                     o["peak_rss_mib"], o["gflops"] * o["ms_per_update"] * 1e6))
    csro_reps = max(2, reps // 3)
    for family, obs, act, n_ctx, brac, lam, scale, gamma in (
            ("point-robot", 2, 2, 1024, False, 25.0, 100.0, 0.9),
            ("cheetah-vel", 20, 6, 100, True, 10.0, 5.0, 0.99)):
        mean, _, rss = measure(lambda: csro_step(obs, act, n_ctx, brac, lam, csro_reps,
                                                          reward_scale=scale, discount=gamma))
        o = omrl_json(omrl, ["csro", "--env", family, "--profile", "paper", "--steps", str(csro_reps)])[0]
        rows.append((f"CSRO step {family} `paper`", o["shape"], mean, o["s_per_step"], rss, o["peak_rss_mib"],
                     o["gflop_per_step"] * 1e9))
    runs = max(3, reps)
    peak_rss_reset()
    per_step, _ = eval_steps(runs)
    rss = peak_rss_mib()
    o = omrl_json(omrl, ["eval", "--env", "point-robot", "--profile", "paper", "--runs", str(runs)])[0]
    rows.append(("evaluation env step, point-robot", "policy + encoder + env", per_step, o["us_per_step"] / 1e6,
                 rss, o["peak_rss_mib"], None))
    return rows


def median(xs):
    xs = sorted(xs)
    return xs[len(xs) // 2] if len(xs) % 2 else 0.5 * (xs[len(xs) // 2 - 1] + xs[len(xs) // 2])


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--omrl", required=True, help="the omrl binary (a release build)")
    p.add_argument("--out", help="directory for vs-pytorch.json (default: print only)")
    p.add_argument("--rounds", type=int, default=3, help="rounds of every workload; the table shows medians")
    p.add_argument("--quick", action="store_true", help="fewer repetitions per round (a smoke run)")
    a = p.parse_args()
    torch.set_num_threads(THREADS)
    import_rss = peak_rss_mib()
    reps = 3 if a.quick else 10
    rounds = [one_round(a.omrl, reps) for _ in range(max(1, a.rounds))]
    rows = []
    for k, (name, shape, *_rest) in enumerate(rounds[0]):
        per = [r[k] for r in rounds]
        t, o = median([x[2] for x in per]), median([x[3] for x in per])
        rss = lambda i: max((x[i] for x in per if x[i] is not None), default=None)
        rows.append({"workload": name, "shape": shape, "pytorch_ms": t * 1e3, "omrl_ms": o * 1e3,
                     "speedup": t / o, "speedups_per_round": [x[2] / x[3] for x in per],
                     "pytorch_peak_rss_mib": rss(4), "omrl_peak_rss_mib": rss(5), "flops": per[0][6]})
    print(f"torch {torch.__version__}, {THREADS} threads each, medians of {len(rounds)} rounds; "
          f"{platform.machine()}; the PyTorch process holds {import_rss:.0f} MiB after `import torch`\n")
    print("| workload | shape | PyTorch ms | omrl ms | speed-up (PyTorch / omrl) | per round | "
          "peak RSS MiB (PyTorch / omrl) |")
    print("|---|---|---|---|---|---|---|")
    fmt = lambda v: "—" if v is None else f"{v:.0f}"
    for r in rows:
        per = ", ".join(f"{x:.2f}" for x in r["speedups_per_round"])
        print(f'| {r["workload"]} | {r["shape"]} | {r["pytorch_ms"]:.3f} | {r["omrl_ms"]:.3f} | '
              f'{r["speedup"]:.2f}× | {per} | {fmt(r["pytorch_peak_rss_mib"])} / {fmt(r["omrl_peak_rss_mib"])} |')
    print("\nWhat 1.5× would take: each workload's products (FLOPs as omrl counts them, the minimum the "
          "algorithm needs) at the rate each side reached, and the rate omrl would need\n")
    print("| workload | GFLOP of products | PyTorch GFLOP/s | omrl GFLOP/s | GFLOP/s needed for 1.5× |")
    print("|---|---|---|---|---|")
    for r in rows:
        if r["flops"] is None:
            continue
        g = r["flops"] / 1e9
        print(f'| {r["workload"]} | {g:.2f} | {g / r["pytorch_ms"] * 1e3:.0f} | {g / r["omrl_ms"] * 1e3:.0f} | '
              f'{1.5 * g / r["pytorch_ms"] * 1e3:.0f} |')
    numerics = mlp_numerics(a.omrl) + sac_numerics(a.omrl)
    print("\nNumerics: the same steps from omrl's initial weights, batches and noise on both sides (MLP: "
          "Adam steps; SAC: whole updates, critic and actor losses)\n")
    print("| workload | steps | largest relative loss difference | largest trained-weight difference (in lr) |")
    print("|---|---|---|---|")
    for r in numerics:
        print(f'| {r["workload"]} | {r["steps"]} | {r["loss_max_rel_diff"]:.1e} | '
              f'{r["weight_max_abs_diff"]:.1e} ({r["weight_max_abs_diff_in_lr"]:.3f}) |')
    if a.out:
        os.makedirs(a.out, exist_ok=True)
        with open(os.path.join(a.out, "vs-pytorch.json"), "w") as f:
            json.dump({"torch": torch.__version__, "threads": THREADS, "rounds": len(rounds),
                       "pytorch_import_rss_mib": import_rss, "rows": rows, "numerics": numerics}, f,
                      indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
