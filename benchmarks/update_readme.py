"""Write the measured numbers of benchmarks/results/*.json into README.md (between the markers)."""

from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- numbers:start -->", "<!-- numbers:end -->"


def _load(name: str):
    path = ROOT / "benchmarks" / "results" / name
    return json.loads(path.read_text()) if path.exists() else None


def _split_label(r: dict, long: bool = False) -> str:
    if r["split"] in ("household", "household-proxy"):
        return (f"`{r['split']}` (pybullet_data objects picked after earlier results, some sharing meshes or "
                f"textures with the catalogue: a development proxy, not held-out household objects)" if long
                else f"`{r['split']}` (development proxy)")
    return f"`{r['split']}`"


def _accuracy(r: dict) -> str:
    """Accuracy with its 95 % interval from a bootstrap over target objects (older results had none)."""
    if "ci95_low" in r:
        return f"{100 * r['accuracy']:.1f} % (95 % interval {100 * r['ci95_low']:.1f}-{100 * r['ci95_high']:.1f})"
    return f"{100 * r['accuracy']:.1f} % (earlier evaluation, no interval)"


def _worst(r: dict) -> str:
    worst = [o for o in r.get("worst_objects", [])[:3] if o["accuracy"] < 1.0]
    if not worst:
        return ""
    return "; worst: " + ", ".join(f"{o['object']} {100 * o['accuracy']:.0f} %" for o in worst)


def table() -> str:
    rows = ["| what | measured | bar | machine |", "| --- | --- | --- | --- |"]
    sim = _load("sim.json")
    if sim:
        m = f"{sim['machine']['cpus']} CPU cores"
        p = sim["primitives"]
        where = f" in clutter ({p['setting']})" if p.get("setting") else " (one object)"
        rows.append(f"| PUSH{where}, wall time | {p['push_s']:.3f} s mean, {p['push_s_max']:.3f} s max | <= 0.5 s "
                    f"| {m} |")
        rows.append(f"| GRASP{where}, wall time | {p['grasp_s']:.3f} s mean, {p['grasp_s_max']:.3f} s max | <= 0.5 s "
                    f"| {m} |")
        rows.append(f"| observation{where} (render 480x360 + heightmaps + ground truth) | "
                    f"{p['observation_ms']:.0f} ms mean, {p['observation_ms_max']:.0f} ms max | <= 100 ms | {m} |")
        full = sim.get("primitives_full_approach")
        if full:
            rows.append(f"| PUSH / GRASP{where}, hand always from the full 0.30 m approach height (same run) | "
                        f"{full['push_s']:.3f} s / {full['grasp_s']:.3f} s mean | - | {m} |")
        for e in sim["eval"]:
            rows.append(f"| `iosg eval coordination --policy {e['policy']}` with {e['workers']} worker(s) | "
                        f"{e['trials_per_minute']:.1f} trials / min ({e['trials']} trials) | - | {m} |")
    gti = _load("gti_oracle.json")
    if gti:
        o = gti["overall"]
        rows.append(f"| heuristic oracle on GTI-format coordination cases via `import-gti` ({gti['source']}) | "
                    f"{100 * o['success_rate']:.1f} % success, {o['mean_motions']:.2f} motions ({o['trials']} trials) "
                    f"| >= 90 % within 5 motions | 2 CPU cores |")
    settle = _load("settle.json")
    if settle:
        what = {"mesh": "mesh file", "shape": "project block", "imported": "mesh file turned, GTI cases imported"}
        for form, f in settle["forms"].items():
            w = f["worst_at"]
            rows.append(f"| settling a packed 3 x 3 grid of {' x '.join(f'{100 * s:.2f}' for s in settle['block_m'])} "
                        f"cm blocks, overlaps {settle['overlaps_mm'][0]:g}-{settle['overlaps_mm'][-1]:g} mm in "
                        f"{settle['overlaps_mm'][1]:g} mm steps x {settle['orientations']} orientations "
                        f"({what.get(form, form)}) | {f['within_limit']} of {f['settles']} with every block within "
                        f"{settle['limit_mm']:g} mm of where placed; farthest {f['worst_placed_mm']:.2f} mm "
                        f"({w['orientation']}, {w['overlap_mm']:.2f} mm overlap), {f['worst_dynamics_mm']:.2f} mm "
                        f"after the separation, peak speed {f['worst_peak_speed_m_s']:.3f} m/s; "
                        f"{f['settle_s_mean']:.2f} s per settle | every block within {settle['limit_mm']:g} mm | "
                        f"{settle['machine']['cpus']} CPU cores |")
    shipped = _load("shipped_heuristic.json")
    if shipped:
        for task, s in shipped["by_task"].items():
            rows.append(f"| heuristic oracle on the shipped {task} cases | {100 * s['success_rate']:.1f} % success, "
                        f"{s['mean_motions']:.2f} motions ({s['trials']} trials) | - | 2 CPU cores |")
        for task, s in (_load("shipped_random.json") or {}).get("by_task", {}).items():
            rows.append(f"| random policy on the shipped {task} cases | {100 * s['success_rate']:.1f} % success, "
                        f"{s['mean_motions']:.2f} motions ({s['trials']} trials) | - | 2 CPU cores |")
    seg = _load("segmenter.json")
    if seg:
        for name, r in seg.items():
            rows.append(f"| `depth` segmenter vs `oracle` on {name} ({r['scenes']} scenes, {r['objects']} objects) | "
                        f"{100 * r['found_fraction']:.1f} % of objects found (IoU >= 0.5), mean IoU "
                        f"{r['mean_iou_matched']:.3f}, {100 * r['spurious_fraction']:.1f} % spurious segments, "
                        f"{r['ms_per_image']:.0f} ms per image | - | 2 CPU cores |")
    tsn = _load("tsn_eval.json")
    if tsn:
        bars = {"test": ">= 96 %", "novel": ">= 90 %", "test:ycb": ">= 97 %", "untextured": ">= 85 %"}
        for r in tsn["results"]:
            rows.append(f"| TSN {tsn['ways']}-way 1-shot, split {_split_label(r, long=True)} ({r['objects']} objects, "
                        f"{r['episodes']} episodes) | {_accuracy(r)}{_worst(r)} | {bars.get(r['split'], '-')} "
                        f"| 2 CPU cores |")
    loso = _load("tsn_eval_loso.json")
    if loso:
        for r in loso["results"]:
            rows.append(f"| leave-one-source-out: TSN trained without `{loso['left_out']}` (same data and schedule), "
                        f"split {_split_label(r)} ({r['objects']} objects, {r['episodes']} episodes) | "
                        f"{_accuracy(r)}{_worst(r)} | - | 2 CPU cores |")
    sim_eval = _load("similarity.json")
    if sim_eval:
        c = sim_eval["config"]
        for group, g in sim_eval["groups"].items():
            o = g["overall"]
            rows.append(f"| `iosg eval-similarity {group} --segmenter {c['segmenter']} --similarity {c['similarity']} "
                        f"--trials {c['trials']}`: target's segment ranked first | {100 * o['top1']:.1f} % of "
                        f"{o['ranked']} trials, mean rank {o['mean_rank']:.2f}, {o['mean_segments']:.1f} segments "
                        f"per trial, {o['no_target_segment']} without a target segment | - | 2 CPU cores |")
        o = sim_eval["overall"]
        rows.append(f"| scene-level, shipped {' + '.join(sim_eval['groups'])} scenes together | "
                    f"{100 * o['top1']:.1f} % of {o['ranked']} trials ranked first | >= 90 % | 2 CPU cores |")
    speed = _load("tsn_speed.json")
    if speed:
        w, c = speed["with_reference"], speed["reference_cached"]
        rows.append(f"| TSN scoring of {speed['segments']} segments, reference embedded in the same call (8 views) | "
                    f"{w['ms_median']:.1f} ms median, {w['ms_p90']:.1f} ms p90 | <= 20 ms | {speed['threads']} CPU threads |")
        rows.append(f"| TSN scoring of {speed['segments']} segments, reference embedding reused (as `--similarity tsn` does) | "
                    f"{c['ms_median']:.1f} ms median, {c['ms_p90']:.1f} ms p90 | <= 20 ms | {speed['threads']} CPU threads |")
    dqn = _load("dqn.json")
    if dqn:
        d, t, th = dqn["decision"], dqn["td_step"], dqn["machine"]["threads"]
        rows.append(f"| DQN decision: {dqn['rotations']} rotations x 2 heads at {dqn['heightmap']}x{dqn['heightmap']} "
                    f"(`{dqn['model']['trunk']}`, {dqn['parameters']} parameters) | {d['ms_median']:.1f} ms median, "
                    f"{d['ms_p90']:.1f} ms p90 | <= 40 ms | {th} CPU threads |")
        rows.append(f"| DQN TD step, batch {t['batch']} (target forward over all rotations, backward, Adam) | "
                    f"{t['ms_median']:.0f} ms median, {t['ms_p90']:.0f} ms p90 | - | {th} CPU threads |")
        st = dqn.get("td_step_stored_future")
        if st:
            rows.append(f"| DQN TD step, batch {st['batch']}, `stored_future` (collate from replay parts, executed "
                        f"rotation forward, backward, Adam) | {st['ms_median']:.0f} ms median, {st['ms_p90']:.0f} ms "
                        f"p90 | - | {th} CPU threads |")
    coord = _load("coordination.json")
    if coord:
        th = coord["machine"]["threads"]
        for variant, d in coord["decision"].items():
            rows.append(f"| one {variant} coordinator decision (perception excluded: s_t, DQN over all rotations and both "
                        f"heads, features, m_t, {'f_a' if variant == 'iosg' else 'five-feature MLP'}) | "
                        f"{d['ms_median']:.1f} ms median, {d['ms_p90']:.1f} ms p90 | <= 50 ms | {th} CPU threads |")
        t = coord.get("training")
        if t:
            warm = t.get("warm_start_iterations") or 0
            if warm:
                rows.append(f"| one `train-dqn` iteration after the warm start (motion, perception with the TSN, "
                            f"TD updates), run `{t['run']}` | {t['s_median_after_warm_start']:.3f} s median "
                            f"({t['iterations'] - warm} iterations; the oracle's {warm}: "
                            f"{t['s_median_warm_start']:.2f} s median) | <= 0.8 s | 2 CPU cores |")
            else:
                rows.append(f"| one `train-dqn` iteration (motion, perception with the TSN, TD update), run "
                            f"`{t['run']}` | {t['s_median']:.3f} s median, {t['s_p90']:.3f} s p90 "
                            f"({t['iterations']} iterations) | <= 0.8 s | 2 CPU cores |")
            if t.get("wall_hours") is not None:
                how = f"a warm start of {warm} oracle iterations, then stages 1-3" if warm else "from scratch"
                rows.append(f"| the shipped model's `train-dqn` run ({t['iterations']} iterations, {how}) | "
                            f"{t['wall_hours']:.2f} h wall | whole run <= 2 h | 2 CPU cores |")
    bar = {"coordination": ">= 90 %, <= 3.0 motions", "confusing": ">= 85 %"}
    for group in ("coordination", "confusing"):
        for policy in ("iosg-coordinator", "gti-coordinator"):
            res = _load(f"eval_{policy}_{group}.json")
            if not res:
                continue
            st = res["overall"]
            cases = res.get("cases", [])
            which = (f", the {len(cases)} cases {', '.join(c['scene'] for c in cases)}, with `tsn-blocks`"
                     if cases else "")
            rows.append(f"| `iosg eval {group} --policy {policy} --trials {res['trials_per_case']}` (shipped model"
                        f"{which}) | "
                        f"{100 * st['success_rate']:.1f} % success, {st['mean_motions']:.2f} motions "
                        f"({st['valid_trials']} valid trials) | {bar[group]} | 2 CPU cores |")
    real = _load("run_real.json")
    if real:
        m = real["median_step"]
        rows.append(f"| `iosg run-real` on the sim camera and robot (hardware code path), shipped {real['group']} scenes, "
                    f"one run each, {real['max_motions']} motions at most, perception `tsn-blocks` | {100 * real['success_rate']:.1f} % success, "
                    f"{real['mean_motions']:.2f} motions; per motion (median of {real['motions_timed']}): capture "
                    f"{1000 * m['capture_s']:.0f} ms, perception {1000 * m['perceive_s']:.0f} ms, decision "
                    f"{1000 * m['decide_s']:.0f} ms, execution {m['execute_s']:.2f} s; replay identical in "
                    f"{real['replay_identical']} of {len(real['runs'])} | - | {real['machine']['cpus']} CPU cores |")
    abl = _load("tsn_ablation.json")
    if abl:
        for r in abl["results"]:
            rows.append(f"| ablation ({abl.get('steps_per_variant', '?')} steps per variant): input `{r['input']}`, "
                        f"loss `{r['loss']}`, split {_split_label(r)} | {_accuracy(r)} | - | 2 CPU cores |")
    return "\n".join(rows)


SCALE_START, SCALE_END = "<!-- scale:start -->", "<!-- scale:end -->"


def scale_table() -> str:
    """Local processes vs Ray, 1 vs 2 workers (benchmarks/bench_scale.py)."""
    scale = _load("scale.json")
    if not scale:
        return "(not measured yet: python benchmarks/bench_scale.py)"
    m = f"{scale['machine']['cpus']} CPU cores"
    where = f"Ray cluster at `{scale['ray_address']}`" if scale.get("ray_address") else "Ray started here"
    rows = [f"Measured on {m}, Ray {scale['ray_version']} ({where}); each set-up ran the same jobs and gave "
            "the same results as the first (`same`).", "",
            "| job | back end | workers | throughput | Ray start-up | same |", "| --- | --- | --- | --- | --- | --- |"]
    c = scale["config"]
    for e in scale["eval"]:
        start = f"{e['ray_start_seconds']:.1f} s" if e.get("ray_start_seconds") is not None else "-"
        rows.append(f"| `iosg eval coordination` heuristic, {e['trials']} trials ({c['trials_per_scene']} per scene) "
                    f"| {e['backend']} | {e['workers']} | {e['trials_per_minute']:.1f} trials / min | {start} "
                    f"| {'yes' if e['same_results'] else 'NO'} |")
    for g in scale["gen_data"]:
        rows.append(f"| `iosg gen-data`, {g['objects']} objects ({c['views']} views + {c['refs']} references each) "
                    f"| {g['backend']} | {g['workers']} | {g['objects_per_minute']:.1f} objects / min | - "
                    f"| {'yes' if g['same_files'] else 'NO'} |")
    actors = _load("actors.json")
    if actors:
        rows += ["", f"`python benchmarks/bench_actors.py`: `iosg train-dqn`'s default first stage (TSN similarity, depth "
                 f"segmenter, full-size DQN), about {actors['iterations']} motions from seed 0, on "
                 f"{actors['machine']['cpus']} CPU cores. Learner busy: TD updates per second of the learner's own "
                 "time.", "",
                 "| set-up | environment steps / s | learner updates / s (wall) | learner busy | motions, episodes |",
                 "| --- | --- | --- | --- | --- |"]
        for r in actors["setups"]:
            busy = f"{r['learner_busy_updates_per_second']:.1f}" if r.get("learner_busy_updates_per_second") else "-"
            rows.append(f"| {r['setup']} | {r['env_steps_per_second']:.2f} | {r['learner_updates_per_second']:.2f} | "
                        f"{busy} | {r['iterations']}, {r['episodes']} |")
        curve = actors.get("curve")
        if curve:
            rows += ["", f"Learning per environment step, {curve['iterations']} motions each "
                     f"(`{Path(curve['png']).name}`):", "",
                     "| run | mean reward, first half | second half | target grasped |",
                     "| --- | --- | --- | --- |"]
            for name in ("serial", "2 local actors"):
                c = curve[name]
                rate = f"{100 * c['target_grasp_rate']:.0f} %" if c["target_grasp_rate"] is not None else "-"
                rows.append(f"| {name} | {c['mean_reward_first_half']:.3f} | {c['mean_reward_second_half']:.3f} | "
                            f"{rate} |")
    return "\n".join(rows)


def main() -> None:
    readme = ROOT / "README.md"
    text = readme.read_text()
    new = re.sub(re.escape(START) + ".*?" + re.escape(END), START + "\n" + table() + "\n" + END, text, flags=re.S)
    new = re.sub(re.escape(SCALE_START) + ".*?" + re.escape(SCALE_END),
                 SCALE_START + "\n" + scale_table() + "\n" + SCALE_END, new, flags=re.S)
    readme.write_text(new)
    print(table())


if __name__ == "__main__":
    main()
