"""Some drifts of the detection benchmark's quick family, by label, through its own simulate/evaluate.

    python bench/detection_subset.py "sanches2013 stiffness -1 %/s blades 1" "sanches2013 stiffness -1 %/s blades 1+2"

Prints per scenario and seed the first WARN and ERROR (data time, s), the true onset and the blade named
at ERROR; the full family and its summary are ``bench/detection.py``.
"""
import concurrent.futures
import pathlib
import sys

sys.path[:0] = [str(pathlib.Path(__file__).resolve().parents[1] / "bench")]
import detection  # noqa: E402


def job(scn):
    r = detection.evaluate(detection.simulate(scn))
    return (f"{scn.label} seed {scn.seed}: warn {r['first_warn_s']} error {r['first_error_s']} "
            f"onset {scn.onset_s:.1f} named {r.get('named_blade')}")


def main() -> int:
    labels = sys.argv[1:]
    drifts, _ = detection.drift_family(detection.QUICK_RATES)
    chosen = [s for s in drifts if s.label in labels]
    print(len(chosen), "scenarios", flush=True)
    with concurrent.futures.ProcessPoolExecutor(2) as pool:
        for line in pool.map(job, chosen):
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
