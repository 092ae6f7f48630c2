#!/usr/bin/python3
"""Stream a recording to a CEP classifier server and print its verdicts.

Usage:
    cep_stream.py --server HOST:PORT RECORDING.csv [--task NAME] [--batch B] [--token-file F]
                  [--rate-hz R] [--realtime] [--window W] [--stubs DIR] [--timeout S]

Reads the recording CSV (SPEC §3: `# key: value` metadata lines, a header row, one row per
sample), opens one cep.v1.Monitor/Stream with the recording's signal columns (px py pz,
qw qx qy qz, tau1..tau7, fx..mz, q1..q7, whichever the file has; `t`, `label`, `event` and
`contact_force` are not sent), sends the frames in batches of B (at most W batches ahead of
their verdicts) and prints one line per verdict:

    SEQ<TAB>T<TAB>LABEL<TAB>REACTION<TAB>MODEL_VERSION[<TAB>error: TEXT]

Lines starting with '#' are comments: the session opened, model switches, and a final summary.

Exit status: 0 when every frame got a verdict and the stream ended OK; 1 when the server
ended the stream with an error (printed as "server ADDR: CODE: message"); 2 for bad arguments or
a bad recording (file:line: reason); 3 when the stream ended OK with fewer verdicts than frames.

Needs Debian's python3-grpcio and python3-protobuf (/usr/bin/python3) and the stubs the build
generates into build/python (`ninja -C build cep_python_stubs`); --stubs or CEP_PYTHON_STUBS
names another folder.
"""
import argparse
import collections
import os
import pathlib
import sys
import threading
import time

SIGNAL_COLUMNS = (["px", "py", "pz", "qw", "qx", "qy", "qz"] + [f"tau{j}" for j in range(1, 8)] +
                  ["fx", "fy", "fz", "mx", "my", "mz"] + [f"q{j}" for j in range(1, 8)])
PROG = "cep_stream.py"


class InputError(Exception):
    """A bad argument or recording; the message is shown as is."""


def load_stubs(stubs_dir):
    """Imports the generated cep.v1 modules from stubs_dir (build/python by default)."""
    folder = pathlib.Path(stubs_dir or os.environ.get("CEP_PYTHON_STUBS") or
                          pathlib.Path(__file__).resolve().parents[2] / "build" / "python")
    if not (folder / "cep" / "v1" / "monitor_pb2.py").is_file():
        raise InputError(f"no generated stubs in {folder} (build them: ninja -C build cep_python_stubs, "
                         "or name the folder with --stubs)")
    sys.path.insert(0, str(folder))
    import grpc  # noqa: E402 (after the path is set, with the stubs)
    from cep.v1 import common_pb2, monitor_pb2, monitor_pb2_grpc  # noqa: E402
    return grpc, common_pb2, monitor_pb2, monitor_pb2_grpc


def parse_recording(path):
    """(metadata dict, signal column names, list of (t, values)) of a SPEC §3 CSV."""
    metadata, header, rows = {}, None, []
    try:
        lines = pathlib.Path(path).read_text(encoding="utf-8").splitlines()
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror}") from e
    for number, line in enumerate(lines, start=1):
        if header is None and line.startswith("#"):
            key, sep, value = line[1:].partition(":")
            if sep:
                metadata[key.strip()] = value.strip()
            continue
        if not line.strip():
            continue
        cells = [c.strip() for c in line.split(",")]
        if header is None:
            header = cells
            if "t" not in header:
                raise InputError(f"{path}:{number}: the header has no 't' column")
            signals = [c for c in SIGNAL_COLUMNS if c in header]
            if not signals:
                raise InputError(f"{path}:{number}: the header names no signal column ({', '.join(SIGNAL_COLUMNS[:3])}, ...)")
            index = [header.index(c) for c in signals]
            t_index = header.index("t")
            continue
        if len(cells) != len(header):
            raise InputError(f"{path}:{number}: {len(cells)} cells, the header has {len(header)}")
        try:
            rows.append((float(cells[t_index]), [float(cells[i]) for i in index]))
        except ValueError as e:
            raise InputError(f"{path}:{number}: not a number: {e}") from e
    if header is None or not rows:
        raise InputError(f"{path}: no header row or no sample rows")
    return metadata, signals, rows


def sample_rate(metadata, rows, path):
    """[Hz] metadata sample_rate_hz, else 1 / the median time step."""
    if "sample_rate_hz" in metadata:
        try:
            return float(metadata["sample_rate_hz"])
        except ValueError as e:
            raise InputError(f"{path}: sample_rate_hz {metadata['sample_rate_hz']!r} is not a number") from e
    steps = sorted(b[0] - a[0] for a, b in zip(rows, rows[1:]))
    if not steps or steps[len(steps) // 2] <= 0:
        raise InputError(f"{path}: cannot tell the sample rate (no sample_rate_hz and no increasing time)")
    return 1.0 / steps[len(steps) // 2]


class Window:
    """At most `size` frame batches without their verdicts: the server buffers only a bounded
    number of responses for a client and ends the stream of one that falls behind."""

    def __init__(self, size):
        self.slots = threading.Semaphore(size)
        self.over = threading.Event()

    def acquire(self):
        """Waits for a free slot; False once the stream is over."""
        while not self.over.is_set():
            if self.slots.acquire(timeout=0.1):
                return True
        return False


def requests(pb, args, columns, rows, rate_hz, window):
    """The stream's requests: open, the frames in batches (paced with --realtime), close."""
    open_request = pb.OpenStream(robot_id=args.robot_id, task=args.task, sample_rate_hz=rate_hz)
    open_request.channels.columns.extend(columns)
    yield pb.StreamRequest(open=open_request)
    start = time.monotonic()
    for first in range(0, len(rows), args.batch):
        if not window.acquire():
            return
        batch = pb.FrameBatch()
        for seq, (t, values) in enumerate(rows[first:first + args.batch], start=first + 1):
            batch.frames.add(seq=seq, t=t, values=values)
        if args.realtime:
            due = start + (first + len(batch.frames) - 1) / rate_hz
            time.sleep(max(0.0, due - time.monotonic()))
        yield pb.StreamRequest(frames=batch)
    yield pb.StreamRequest(close=pb.CloseStream())


def enum_word(enum, value, prefix):
    """'task_contact' for CONTACT_CLASS_TASK_CONTACT."""
    return enum.Name(value)[len(prefix):].lower()


def stream(args):
    grpc, common_pb2, pb, pb_grpc = load_stubs(args.stubs)
    metadata, columns, rows = parse_recording(args.recording)
    rate_hz = args.rate_hz or sample_rate(metadata, rows, args.recording)
    call_metadata = []
    if args.token_file:
        token = pathlib.Path(args.token_file).read_text(encoding="utf-8").strip()
        if not token:
            raise InputError(f"--token-file {args.token_file}: empty")
        call_metadata.append(("authorization", "Bearer " + token))
    counts = collections.Counter()
    labels, reactions, versions = collections.Counter(), collections.Counter(), collections.Counter()
    window = Window(args.window)
    with grpc.insecure_channel(args.server) as channel:
        responses = pb_grpc.MonitorStub(channel).Stream(
            requests(pb, args, columns, rows, rate_hz, window), metadata=call_metadata, timeout=args.timeout)
        try:
            for response in responses:
                kind = response.WhichOneof("kind")
                if kind == "opened":
                    o = response.opened
                    print(f"# opened session {o.session_id}: model version {o.model_version} "
                          f"({enum_word(common_pb2.DetectionMethod, o.method, 'DETECTION_METHOD_')}), "
                          f"window {o.window_length} samples, {len(columns)} columns")
                elif kind == "verdicts":
                    window.slots.release()
                    for v in response.verdicts.verdicts:
                        label = enum_word(common_pb2.ContactClass, v.label, "CONTACT_CLASS_")
                        reaction = enum_word(pb.ReactionKind, v.reaction.kind, "REACTION_KIND_")
                        line = f"{v.seq}\t{v.t:.6f}\t{label}\t{reaction}\t{v.model_version}"
                        print(line + (f"\terror: {v.error}" if v.error else ""))
                        counts["verdicts"] += 1
                        counts["rejected"] += 1 if v.error else 0
                        counts["dropped"] += v.dropped_before
                        labels[label] += 1
                        reactions[reaction] += 1
                        versions[v.model_version] += 1
                elif kind == "model_switched":
                    s = response.model_switched
                    print(f"# model switched from version {s.from_version} to {s.to_version} at seq {s.at_seq}")
        except grpc.RpcError as e:
            print(f"{PROG}: server {args.server}: {e.code().name}: {e.details()}", file=sys.stderr)
            return 1
        finally:
            window.over.set()
    words = lambda c: ", ".join(f"{k}={n}" for k, n in sorted(c.items())) or "none"  # noqa: E731
    print(f"# summary: frames {len(rows)}, verdicts {counts['verdicts']}, rejected {counts['rejected']}, "
          f"dropped {counts['dropped']}; labels {words(labels)}; reactions {words(reactions)}; "
          f"model versions {words(versions)}")
    if counts["verdicts"] != len(rows):
        print(f"{PROG}: server {args.server}: {counts['verdicts']} verdicts for {len(rows)} frames", file=sys.stderr)
        return 3
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    parser.add_argument("--server", required=True, help="HOST:PORT of cep-server's Monitor service")
    parser.add_argument("recording", help="recording CSV (SPEC §3)")
    parser.add_argument("--task", default="", help="task name sent in open (DBM and HYBRID models need it)")
    parser.add_argument("--batch", type=int, default=10, help="frames per FrameBatch message (default 10)")
    parser.add_argument("--token-file", help="file holding a bearer token for the server")
    parser.add_argument("--robot-id", default="py-client", help="robot id sent in open (default py-client)")
    parser.add_argument("--rate-hz", type=float, default=0.0,
                        help="sample rate declared in open [Hz] (default: the recording's)")
    parser.add_argument("--realtime", action="store_true", help="pace the frames at the sample rate")
    parser.add_argument("--window", type=int, default=8,
                        help="frame batches sent ahead of their verdicts (default 8; the server ends the stream "
                             "of a client that leaves too many responses unread)")
    parser.add_argument("--stubs", help="folder of the generated cep/v1 stubs (default build/python)")
    parser.add_argument("--timeout", type=float, default=120.0, help="deadline of the whole stream [s] (default 120)")
    args = parser.parse_args(argv)
    if args.batch < 1:
        parser.error(f"--batch {args.batch}: must be at least 1")
    if args.window < 1:
        parser.error(f"--window {args.window}: must be at least 1")
    try:
        return stream(args)
    except InputError as e:
        print(f"{PROG}: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 1


if __name__ == "__main__":
    sys.exit(main())
