"""pixood on a Ray cluster: `python -m pixood.ray detect|eval` (docs/scale.md).

Each worker is a Ray actor holding one pixood.Model and one Session; the driver lists the frames with the CLI's own
code (pixood_tools), hands them out in small batches and records what finished, so that a rerun skips it.
- detect writes the files `pixood detect` writes (the same FrameWriter), under the same mirrored stems;
- eval runs `pixood eval`'s pixel pass over shards of frames, each into a state folder of its own (the float16
  histograms and per-frame rows `pixood eval` checkpoints); the driver joins them in frame order into one run
  state and lets `pixood eval` finish it as a resumed run (segment pass, worst-frame overlays, report folder), so
  the report is the one a single process writes. The shards' states are on the shared output folder.
Actors are restarted and their tasks retried by Ray when a worker dies (max_restarts / max_task_retries).
"""
import json
import os
import shutil

__all__ = ["run_detect", "run_eval"]

STATE = ".pixood-ray"


def _ray():
    try:
        import ray
    except ImportError as e:  # pragma: no cover - the venv has it
        raise SystemExit(f"pixood.ray needs Ray (pip install ray): {e}")
    return ray


def _session_options(args):
    return dict(backend=args.backend, precision=args.precision, scoring=args.scoring, classes=args.classes,
                label=args.size, threads=args.threads)


def _actor(ray, cls):
    # One CPU per worker; a dead worker's actor is restarted and its unfinished tasks are run again.
    return ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=-1)(cls)


class _DetectWorker:
    def __init__(self, model, options, threshold, save_heatmap, save_classes):
        import pixood
        from pixood._pixood import tools
        self.model = pixood.Model(model)
        self.session = self.model.session(class_map=True, **options)
        self.writer = tools.FrameWriter(self.model, self.session, threshold, save_heatmap, save_classes)

    def pid(self):
        return os.getpid()

    def detect(self, items):
        for image, _, stem in items:
            os.makedirs(os.path.dirname(stem), exist_ok=True)
            self.writer.run(self.session, image, stem)
        return [rel for _, rel, _ in items]


class _EvalWorker:
    def __init__(self, options):
        from pixood._pixood import tools
        self.tools = tools
        self.options = options

    def pid(self):
        return os.getpid()

    def eval(self, shard, begin, end, out):
        # Resumes from the shard's own checkpoints when a retried task finds them.
        self.tools.run_eval(**self.options, out=out, shard_begin=begin, shard_end=end)
        return shard


def _run(ray, pool, calls, on_done):
    """Runs calls (method, args) over the actors, a new one on each actor as soon as it is free."""
    pending, free, queue = {}, list(pool), list(calls)
    while queue or pending:
        while queue and free:
            actor = free.pop()
            method, args = queue.pop(0)
            pending[getattr(actor, method).remote(*args)] = actor
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            free.append(pending.pop(ref))
            on_done(ray.get(ref))


def _start(args):
    ray = _ray()
    if not ray.is_initialized():
        kw = dict(address=args.address) if args.address else dict(num_cpus=args.workers, include_dashboard=False)
        ray.init(log_to_driver=False, configure_logging=False, **kw)
    return ray


def _state_dir(out, settings):
    """out/.pixood-ray/ keyed by the settings: another run's state is discarded, not mixed in."""
    d = os.path.join(out, STATE)
    os.makedirs(d, exist_ok=True)
    key = os.path.join(d, "settings.json")
    text = json.dumps(settings, sort_keys=True)
    if os.path.exists(key) and open(key).read() != text:
        for f in os.listdir(d):
            p = os.path.join(d, f)
            shutil.rmtree(p) if os.path.isdir(p) else os.remove(p)
    with open(key, "w") as f:
        f.write(text)
    return d


def _model_identity(path):
    st = os.stat(path)
    return {"path": os.path.realpath(path), "bytes": st.st_size, "mtime_ns": st.st_mtime_ns}


def run_detect(args, log=print):
    """`pixood detect` over a Ray cluster: returns (computed, skipped) frame counts."""
    import pixood
    from pixood._pixood import tools
    opts = _session_options(args)
    m = pixood.Model(args.model)
    probe = tools.FrameWriter(m, m.session(class_map=True, **opts), args.threshold, args.save_heatmap,
                              args.save_classes)
    items = tools.list_inputs(args.input, args.output, probe.suffixes)
    # The resume record pixood detect keeps (detect/run_journal.h): a frame is done while the settings, its input
    # file and its output files are as recorded; its input is stamped before the work starts.
    settings = {"model": _model_identity(args.model), "options": opts}
    journal = tools.RunJournal(args.output, json.dumps(settings, sort_keys=True))
    todo = [it for it in items if journal.state(probe, it[1], it[0], it[2]) != "done"]
    stamps = {rel: tools.RunJournal.stamp(image) for image, rel, _ in todo}
    stems = {rel: stem for _, rel, stem in todo}
    log(f"{len(items)} image(s): {len(items) - len(todo)} already done, {len(todo)} to compute on "
        f"{args.workers} worker(s)")
    ray = _start(args)
    cls = _actor(ray, _DetectWorker)
    pool = [cls.remote(args.model, opts, args.threshold, args.save_heatmap, args.save_classes)
            for _ in range(args.workers)]
    batches = [todo[i:i + args.batch] for i in range(0, len(todo), args.batch)]

    def record(rels):
        for rel in rels:
            journal.record(probe, rel, stamps[rel], stems[rel])
    _run(ray, pool, [("detect", (b,)) for b in batches], record)
    return len(todo), len(items) - len(todo)


def eval_options(args):
    """`pixood eval`'s options (tools.run_eval keywords) from the command line's."""
    return dict(dataset=args.dataset, root=args.root, models=[args.model], protocol=args.protocol, subset=args.subset,
                roi=args.roi, mask_map=args.mask_map, mask_suffix=args.mask_suffix, laf_root=args.laf_root,
                sizes=str(args.size) if args.size else "", scoring=args.scoring, classes=args.classes or "",
                backend=args.backend, precision=args.precision, compat=args.compat, segments=args.segments,
                track=args.track, worst=args.worst, threads=args.threads)


def run_eval(args, log=print):
    """`pixood eval` of one model over a Ray cluster: writes the report folder args.out (report.json, report.md,
    frames.csv, plots, overlays) as `pixood eval` does; returns its summary (dict)."""
    from pixood._pixood import tools
    options = eval_options(args)
    dataset = dict(kind=args.dataset, root=args.root, subset=args.subset, mask_map=args.mask_map,
                   mask_suffix=args.mask_suffix, laf_root=args.laf_root, roi=args.roi)
    frames = tools.EvalDataset(**dataset).frames
    settings = {"model": _model_identity(args.model), "options": options, "frames": [f["id"] for f in frames],
                "shard": args.batch}
    state = _state_dir(args.out, settings)
    merged = os.path.join(state, "merged")
    shards = [(i, min(i + args.batch, len(frames))) for i in range(0, len(frames), args.batch)]
    shard_dir = [os.path.join(state, f"shard_{k:06d}") for k in range(len(shards))]
    finished = [os.path.exists(d + ".done") for d in shard_dir]
    if os.path.exists(merged):
        finished = [True] * len(shards)
    log(f"{len(frames)} frame(s) in {len(shards)} shard(s): {sum(finished)} done, {len(shards) - sum(finished)} to "
        f"compute on {args.workers} worker(s)")
    if not os.path.exists(merged):
        todo = [k for k in range(len(shards)) if not finished[k]]
        if todo:
            ray = _start(args)
            cls = _actor(ray, _EvalWorker)
            pool = [cls.remote(options) for _ in range(min(args.workers, len(todo)))]

            def record(k):
                open(shard_dir[k] + ".done", "w").close()  # after the shard's state is complete on disk
            _run(ray, pool, [("eval", (k, *shards[k], shard_dir[k])) for k in todo], record)
        tools.merge_eval_shards(args.out, shard_dir)
        open(merged, "w").close()
        for d in shard_dir:  # merged (hard links or copies): the shards' own folders are no longer needed
            shutil.rmtree(d, ignore_errors=True)
    # The whole run's state is complete: pixood eval restores it and writes the report (plus, with --segments,
    # the segment pass over the cached maps, and the worst frames' overlays: a few detections) here, on the driver.
    return tools.run_eval(**options, out=args.out)
