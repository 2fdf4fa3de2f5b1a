"""Writes docs/results.md's issue-3 section from results/issue3 (run after the campaign)."""
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
R = os.path.join(ROOT, "results/issue3/sacred")


def table(path, *extra):
    out = subprocess.run([sys.executable, "-m", "decomarl.summarise", "--markdown", path, *extra],
                         capture_output=True, text=True, check=True, cwd=ROOT).stdout
    return out.replace(R + "/", "").strip()


def groups(c, k):
    v = c[k]
    return v if v in ("shared", "individual") else "[[0],[1..9]]"


def swimmer_rows(root=R, checks=False):
    """One row per Swimmer run under ``root``: settings, test returns, critic loss, Q_tot, saturation."""
    head = "| env | method | seed | groups (actor / critic) | τ | " + ("critic clip | mixer | λ | policy delay | " if checks else "") + \
        "tests every 20k steps and at the end (100k; 104k with 8 envs) | best | final critic loss | final Q_tot mean | final saturated | wall-clock |"
    rows = [head, "|" + "---|" * 5 + "---:|" * (4 if checks else 0) + "---|" + "---:|" * 5]
    for env in ("swimmer", "swimmer_10x2"):
        for alg in ("jad3", "facmac", "td3"):
            d = os.path.join(root, env, alg)
            if not os.path.isdir(d):
                continue
            for rid in sorted((x for x in os.listdir(d) if x.isdigit()), key=int):
                p = os.path.join(d, rid)
                if not os.path.exists(os.path.join(p, "metrics.json")):
                    continue
                m = json.load(open(os.path.join(p, "metrics.json")))
                c = json.load(open(os.path.join(p, "config.json")))
                run = json.load(open(os.path.join(p, "run.json")))
                v = m["test_return_mean"]["values"]
                result = run.get("result") if isinstance(run.get("result"), dict) else {}
                wall_s = result.get("wall_clock_s")
                sat = m.get("actor_saturated", {}).get("values")
                extra = (f"{c['critic_grad_norm_clip']:g} | {c['mixer_args']['mixing_embed_dim'] if c['mixer'] else 'none'} | "
                         f"{c.get('actor_preact_reg', 0):g} | {c.get('policy_delay', '-')} | ") if checks else ""
                rows.append(f"| {env} | {alg} | {c['seed']} | "
                            + ("single-agent view" if alg == "td3" else f"{groups(c, 'actor_groups')} / {groups(c, 'critic_groups')}")
                            + " | "
                            f"{c['target_tau']} | {extra}" + " / ".join(f"{x:.1f}" for x in v) + f" | {max(v):.1f} | "
                            f"{m['critic_loss']['values'][-1]:.3g} | {m['q_taken_mean']['values'][-1]:.3g} | "
                            + (f"{sat[-1]:.2f}" if sat else "-") + " | "
                            + (f"{wall_s:.0f} s" if wall_s else "stopped") + " |")
    return "\n".join(rows)


PB = os.path.join(R, "pistonball_continuous")
LAST = ["--last", "actor_saturated", "actor_grad_norm"]
parts = ["### JAD3 (individual and joint actor update)",
         table(os.path.join(PB, "jad3"), "--group-by", "actor_update", "actor_preact_reg", *LAST)]
for alg, name in (("facmac", "FACMAC"), ("iql_continuous", "continuous IQL"), ("maddpg", "MADDPG"), ("td3", "TD3 (single-agent view)")):
    if os.path.isdir(os.path.join(PB, alg)):
        by = ["--group-by", "actor_preact_reg"] if alg in ("facmac", "maddpg") else []
        last = LAST if alg in ("facmac", "maddpg") else ["--last", "actor_grad_norm"]  # runs before the saturation log
        parts += [f"### {name}", table(os.path.join(PB, alg), *by, *last)]
text = "\n\n".join(parts)
doc = os.path.join(ROOT, "docs/results.md")
s = open(doc).read()
a, b = "<!-- issue3-pistonball -->", "<!-- /issue3-pistonball -->"
s = s[: s.index(a) + len(a)] + "\n" + text + "\n" + s[s.index(b):]
a, b = "<!-- issue3-swimmer -->", "<!-- /issue3-swimmer -->"
s = s[: s.index(a) + len(a)] + "\n" + swimmer_rows() + "\n" + s[s.index(b):]
CHECKS = os.path.join(ROOT, "results/checks/sacred")
a, b = "<!-- issue3-swimmer-checks -->", "<!-- /issue3-swimmer-checks -->"
if os.path.isdir(CHECKS) and a in s:
    s = s[: s.index(a) + len(a)] + "\n" + swimmer_rows(CHECKS, checks=True) + "\n" + s[s.index(b):]
open(doc, "w").write(s)
print(text)
print(swimmer_rows())
