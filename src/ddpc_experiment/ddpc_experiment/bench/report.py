"""The benchmark results as a readable table, with each target beside its figure."""

from __future__ import annotations

from ddpc_experiment.bench.baseline import beside_baseline, load_baseline


def _check(ok: bool) -> str:
    return "meets" if ok else "MISSES"


def _ms(entry) -> str:
    return f"{entry['median_us']:.0f} / {entry['p99_us']:.0f}"


def format_bench(result: dict) -> str:
    m = result["machine"]
    head = [f"ddpc benchmarks: {m['cpus']} cores, Python {m['python']} ({m['platform']})", ""]
    sections = (_estimator(result), _control_cycle(result), _stack(result), _memory(result), _messaging(result),
                _fleet(result), beside_baseline(result, load_baseline()), _console(result))
    return "\n".join(head + [line for section in sections for line in section])


def _estimator(result: dict) -> list[str]:
    lines = ["1. Estimator update per sample (median / p99 µs)", "",
              "| r | n_y = n_u | n | nr | fast (Π ⊗ I_r) | full (nr × nr) | speed-up |", "|---|---|---|---|---|---|---|"]
    for row in result["estimator"]:
        lines.append(f"| {row['r']} | {row['n_y']} | {row['n']} | {row['nr']} | {row['fast']['median_us']:.1f} / "
                     f"{row['fast']['p99_us']:.1f} | {row['full']['median_us']:.1f} / {row['full']['p99_us']:.1f} | "
                     f"{row['speedup']:.1f}× |")
    paper = result["estimator"][0]
    lines += ["", f"target (paper size): fast ≤ 30 µs median → {paper['fast']['median_us']:.1f} µs "
                  f"({_check(paper['fast']['median_us'] <= 30)}); ≥ 5× the full filter → {paper['speedup']:.1f}× "
                  f"({_check(paper['speedup'] >= 5)})", ""]
    return lines


def _control_cycle(result: dict) -> list[str]:
    lines = ["2. Control cycle, sample in → flows out (median / p99 µs)", "",
              "| law | n_p | realization | QP build | solve (product) | total | OSQP updated | OSQP from scratch | DAQP | max first-move gap to DAQP (× Q_max) |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    ms = _ms
    for row in result["control_cycle"]:
        if row["law"] == "minls":
            lines.append(f"| min-LS | – | – | – | – | {ms(row['total'])} | – | – | – | – |")
            continue
        lines.append(f"| MPC | {row['np']} | {ms(row['realization'])} | {ms(row['build'])} | {ms(row['solve'])} | "
                     f"{ms(row['total'])} | {ms(row['osqp_update'])} | {ms(row['osqp_from_scratch'])} | "
                     f"{ms(row['daqp'])} | {row['first_move_gap_vs_daqp']['max']:.1e} |")
    pc20 = next((r for r in result["control_cycle"] if r.get("np") == 20), None)
    if pc20:
        lines += ["", f"target MPC n_p = 20: median ≤ 300 µs → {pc20['total']['median_us']:.0f} µs "
                      f"({_check(pc20['total']['median_us'] <= 300)}); p99 ≤ 1 ms → {pc20['total']['p99_us']:.0f} µs "
                      f"({_check(pc20['total']['p99_us'] <= 1000)}); OSQP set up once vs from scratch: "
                      f"{pc20['osqp_from_scratch']['median_us'] / pc20['osqp_update']['median_us']:.1f}× faster"]
    return lines + _constrained_cycle(result)


def _constrained_cycle(result: dict) -> list[str]:
    rows = result.get("constrained_cycle") or []
    if not rows:
        return []
    lines = ["", "2b. MPC n_p = 20 with h3 <= 0.3 m (soft), each backend in its own closed loop (median / p99 µs)", "",
             "| backend | reference | whole law per sample | solver, when needed | samples solved / exact shortcut / "
             "fallback | Σe²/N | max h3 (m) |", "|---|---|---|---|---|---|---|"]
    for row in rows:
        s = row["statuses"]
        lines.append(f"| {row['backend']} | {'preview' if row['preview'] else 'held'} | {_ms(row['total'])} | "
                     f"{_ms(row['solve'])} | {s.get('solved', 0) + s.get('solved inaccurate', 0)} / "
                     f"{s.get('unconstrained', 0)} / {s.get('fallback', 0)} | {row['e2']:.4e} | {row['h3_max']:.4f} |")
    default = [r for r in rows if r["backend"] == "daqp"]
    if default:
        worst = max(r["total"]["p99_us"] for r in default)
        lines += ["", f"target (default backend, DAQP): p99 ≤ 1 ms → {worst:.0f} µs ({_check(worst <= 1000)})"]
    return lines


def _stack(result: dict) -> list[str]:
    s = result["stack"]
    lines = ["", f"3. Whole stack, paper scenario ({s['samples']} samples, lockstep)", "",
              "| run | wall (s, incl. start-up) | samples/s | × real time | overhead vs plain loop |", "|---|---|---|---|---|"]
    for key, label, overhead in (("plain_loop", "plain in-process loop", 1.0),
                                 ("one_process", "three nodes, one process, DDS", s["overhead_one_process"]),
                                 ("three_processes", "three processes, DDS", s["overhead_three_processes"])):
        row = s[key]
        lines.append(f"| {label} | {row['wall_s']:.2f} | {row['samples_per_s']:.0f} | {row['faster_than_real_time']:.0f} | "
                     f"{overhead:.1f}× |")
    three = s["three_processes"]
    lines += ["", f"target: three processes ≤ 5 s → {three['wall_s']:.2f} s ({_check(three['wall_s'] <= 5)}), "
                  f"> 300× real time → {three['faster_than_real_time']:.0f}× ({_check(three['faster_than_real_time'] > 300)})"]
    return lines


def _memory(result: dict) -> list[str]:
    s = result["stack"]
    lines = ["", "4. Memory (peak resident, MB)", "",
              "| process | paper scenario peak | soak: early (20-30 pct) | soak: end (last 10 pct) | soak: growth |", "|---|---|---|---|---|"]
    soak = result["memory_soak"]
    for name, peak in s["peak_rss_mb"].items():
        node = soak["nodes"].get(name, {})
        lines.append(f"| {name} | {peak:.1f} | {node.get('rss_early_mb', float('nan')):.1f} | "
                     f"{node.get('rss_end_mb', float('nan')):.1f} | {node.get('growth_mb', float('nan')):+.1f} |")
    worst = max(v for k, v in s["peak_rss_mb"].items() if k != "orchestrator")
    growth = max((n["growth_mb"] for k, n in soak["nodes"].items() if k != "orchestrator"), default=float("nan"))
    lines += ["", f"soak: {soak['samples']} samples in realtime mode at {soak['rate']:g}× ({soak['wall_s']:.0f} s wall). "
                  f"target ≤ 80 MB per node → {worst:.1f} MB ({_check(worst <= 80)}); "
                  f"largest node growth over the soak {growth:+.1f} MB"]
    return lines


def _messaging(result: dict) -> list[str]:
    msg = result["messaging"]
    return ["", f"5. Messaging: one {msg['payload_bytes']}-byte sample, round trip on loopback (µs)", "",
              "| path | median | p99 |", "|---|---|---|",
              f"| DDS (rclpy nodes, two processes) | {msg['dds']['median_us']:.0f} | {msg['dds']['p99_us']:.0f} |",
              f"| raw UDP, same payload (Python) | {msg['udp']['median_us']:.0f} | {msg['udp']['p99_us']:.0f} |",
              "", f"target ≤ 5× the raw floor → {msg['ratio_median']:.1f}× ({_check(msg['ratio_median'] <= 5)})"]


def _fleet(result: dict) -> list[str]:
    rows = result.get("fleet") or []
    if not rows:
        return []
    lines = ["", "6. Fleet: N loops in realtime (Ts = 5 s), whole loops in a container process per hundred, lean nodes",
             "",
             "| law | loops | samples per loop | late | p99 latency after the first sample (ms) | p99 with it (ms) | "
             "CPU per loop-sample (µs) | memory per loop (MB) | meets |", "|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        lines.append(f"| {row['law']} | {row['loops']} | {row['samples_per_loop']} | {row['late']} | "
                     f"{row['p99_latency_s'] * 1e3:.0f} | {row['p99_latency_first_s'] * 1e3:.0f} | "
                     f"{'–' if row['cpu_us_per_loop_sample'] is None else round(row['cpu_us_per_loop_sample'])} | "
                     f"{row['memory_mb_per_loop']:.2f} | "
                     f"{'yes' if row['meets'] else 'no'} |")
    capacity = {row["law"]: row["capacity"] for row in rows}
    pc = capacity.get("mpc", 0)
    lines += ["", "capacity (no late sample, p99 levels -> flows <= 0.5 s): "
              + ", ".join(f"{law} {value} loops" for law, value in capacity.items())
              + f"; target ≥ 1000 PC n_p = 20 loops → {pc} ({_check(pc >= 1000)})"]
    lines += _floor(result, rows)
    soak = result.get("fleet_soak")
    if soak:
        memory, cpu = soak["memory_mb_per_loop"], soak["cpu_us_per_loop_sample"]
        lines += ["", f"soak: {soak['loops']} {soak['law']} loops for {soak['duration_s']:.0f} s, "
                      f"{soak['loop_samples']} loop-samples: late {soak['late']}, failed loops {soak['failed']}, "
                      f"p99 latency {soak['p99_latency_s'] * 1e3:.0f} ms",
                  "", "| over the soak | first tenth (training) | middle tenth | last tenth | growth, middle to end |",
                  "|---|---|---|---|---|",
                  f"| memory per loop (MB) | {memory['early']:.3f} | {memory['middle']:.3f} | {memory['end']:.3f} | "
                  f"{memory['end'] - memory['middle']:+.3f} |",
                  f"| CPU per loop-sample (µs) | {cpu['early']:.0f} | {cpu['middle']:.0f} | {cpu['end']:.0f} | "
                  f"{cpu['end'] - cpu['middle']:+.0f} |"]
    return lines


def _floor(result: dict, rows: list[dict]) -> list[str]:
    lines = []
    for key in ("rclpy_floor", "rclpy_floor_contract", "rclpy_floor_monitored"):
        floor = result.get(key)
        if not floor:
            continue
        cpu, memory = floor["cpu_us_per_loop_sample"], floor["memory_mb_per_loop"]
        what = "three messages a loop-sample" if floor["messages"] == 3 else "the fleet's seven messages a " + \
            ("loop-sample, read by monitors in another process" if floor["monitor"] else "loop-sample")
        lines += ["", f"rclpy floor (bench/floor.py), {what}: {floor['loops']} loops of three bare "
                      f"rclpy nodes, no ddpc code, {floor['workers']} process(es): {cpu:.0f} µs CPU per loop-sample, "
                      f"{memory:.2f} MB per loop"]
        fleet = next((row for row in rows if row["law"] == "mpc" and row["loops"] == floor["loops"]), None)
        if fleet and fleet["cpu_us_per_loop_sample"] is not None:
            lines.append(f"the fleet's {floor['loops']} MPC loops: {fleet['cpu_us_per_loop_sample'] / cpu:.1f}× its "
                         f"CPU, {fleet['memory_mb_per_loop'] / memory:.1f}× its memory; target ≤ 1.5 ms → "
                         f"{fleet['cpu_us_per_loop_sample'] / 1e3:.2f} ms "
                         f"({_check(fleet['cpu_us_per_loop_sample'] <= 1500)}), ≤ 1 MB → "
                         f"{fleet['memory_mb_per_loop']:.2f} MB ({_check(fleet['memory_mb_per_loop'] <= 1.0)}); "
                         f"the floor alone: {_check(cpu <= 1500)} and {_check(memory <= 1.0)}")
    return lines


def _console(result: dict) -> list[str]:
    console = result.get("console")
    if not console:
        return []
    latency, filters = console["latency_s"], console["filter_s"]
    listed = console["listed_all_after_s"]
    return ["", f"8. Console beside {console['loops']} loops' traffic (Ts = 5 s; bench/console.py), two faceplates "
                "and the fleet table open in headless chromium", "",
            "| figure | median | max |", "|---|---|---|",
            f"| sample published → point drawn in a faceplate (ms), {console['samples_drawn']} samples | "
            f"{1e3 * latency['median']:.0f} | {1e3 * latency['max']:.0f} |" if latency else
            "| sample published → point drawn | no sample drawn | |",
            f"| fleet table: filter typed → the loop's row shown (ms) | {1e3 * filters['median']:.0f} | "
            f"{1e3 * filters['max']:.0f} |" if filters else "| fleet table filter | not measured | |",
            "", f"every loop listed {listed:.0f} s after the table opened" if listed is not None else
            f"the table did not list all {console['loops']} loops before the measurement began",
            f"console: {100 * console['console_cpu_fraction']:.0f} % of one core, "
            f"{console['console_memory_mb']:.0f} MB, over {console['seconds']:.0f} s"]
