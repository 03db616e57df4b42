"""pixood on a Ray cluster: `python -m pixood.ray detect|eval` (docs/scale.md).

Each worker is a Ray actor holding one pixood.Model and one Session; the driver lists the frames with the CLI's own
code (pixood_tools), hands them out in small batches and records what finished, so that a rerun skips it.
- detect writes the files `pixood detect` writes (the same FrameWriter), under the same mirrored stems;
- eval runs shards of frames, each returning one PixelAccumulator per protocol (float16 histograms, picklable);
  the driver merges them (counts add, so the merge is exact and order-free) into the metrics `pixood eval` reports.
Actors are restarted and their tasks retried by Ray when a worker dies (max_restarts / max_task_retries).
"""
import json
import os
import pickle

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
    def __init__(self, model, options, dataset, protocols):
        import pixood
        from pixood._pixood import tools
        self.pixood = pixood
        self.model = pixood.Model(model)
        self.session = self.model.session(**options)
        self.dataset = tools.EvalDataset(**dataset, protocols=protocols)
        self.frames = self.dataset.frames
        self.protocols = protocols

    def pid(self):
        return os.getpid()

    def eval(self, shard, indices):
        accs = [self.pixood.metrics.PixelAccumulator() for _ in self.protocols]
        for i in indices:
            f = self.frames[i]
            if not f["image_path"]:
                raise self.pixood.Error(f"frame {f['id']}: its image was not found (needed with --model)")
            gts = self.dataset.ground_truth(i, self.protocols)
            scores = self.session.detect(self.pixood.load_rgb(f["image_path"]), layout="chw").anomaly
            if scores.shape != gts[0].shape:
                raise self.pixood.Error(f"frame {f['id']}: the image {f['image_path']} is {scores.shape[1]}x"
                                        f"{scores.shape[0]} but its labels are {gts[0].shape[1]}x{gts[0].shape[0]}")
            for acc, gt in zip(accs, gts):
                acc.add(scores, gt, f["id"])
        return shard, accs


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
            os.remove(os.path.join(d, f))
    with open(key, "w") as f:
        f.write(text)
    return d


def _model_identity(path):
    st = os.stat(path)
    return {"path": os.path.abspath(path), "bytes": st.st_size, "mtime": st.st_mtime_ns}


def run_detect(args, log=print):
    """`pixood detect` over a Ray cluster: returns (computed, skipped) frame counts."""
    import pixood
    from pixood._pixood import tools
    opts = _session_options(args)
    m = pixood.Model(args.model)
    probe = tools.FrameWriter(m, m.session(class_map=True, **opts), args.threshold, args.save_heatmap,
                              args.save_classes)
    items = tools.list_inputs(args.input, args.output, probe.suffixes)
    settings = {"model": _model_identity(args.model), "options": opts, "threshold": probe.threshold,
                "outputs": probe.suffixes, "input": os.path.abspath(args.input)}
    state = _state_dir(args.output, settings)
    journal = os.path.join(state, "done.txt")
    done = set(open(journal).read().split("\n")) if os.path.exists(journal) else set()
    todo = [it for it in items if not (it[1] in done and all(os.path.exists(it[2] + s) for s in probe.suffixes))]
    log(f"{len(items)} image(s): {len(items) - len(todo)} already done, {len(todo)} to compute on "
        f"{args.workers} worker(s)")
    ray = _start(args)
    cls = _actor(ray, _DetectWorker)
    pool = [cls.remote(args.model, opts, args.threshold, args.save_heatmap, args.save_classes)
            for _ in range(args.workers)]
    batches = [todo[i:i + args.batch] for i in range(0, len(todo), args.batch)]
    with open(journal, "a") as j:
        def record(rels):
            j.write("".join(r + "\n" for r in rels))
            j.flush()
        _run(ray, pool, [("detect", (b,)) for b in batches], record)
    return len(todo), len(items) - len(todo)


def run_eval(args, log=print):
    """Pooled pixel metrics of a model on a dataset over a Ray cluster; writes OUT/report.json, returns its dict."""
    import pixood
    from pixood._pixood import tools
    opts = _session_options(args)
    dataset = dict(kind=args.dataset, root=args.root, subset=args.subset, mask_map=args.mask_map,
                   mask_suffix=args.mask_suffix, laf_root=args.laf_root, roi=args.roi)
    ds = tools.EvalDataset(**dataset)
    protocols = args.protocol.split(",") if args.protocol else ds.protocols[:1]
    ds = tools.EvalDataset(**dataset, protocols=protocols)
    frames = ds.frames
    m = pixood.Model(args.model)
    settings = {"model": _model_identity(args.model), "options": opts, "dataset": dataset, "protocols": protocols,
                "frames": [f["id"] for f in frames], "shard": args.batch}
    state = _state_dir(args.out, settings)
    shards = [list(range(i, min(i + args.batch, len(frames)))) for i in range(0, len(frames), args.batch)]
    done = {}
    for k in range(len(shards)):
        path = os.path.join(state, f"shard_{k:06d}.pkl")
        if os.path.exists(path):
            with open(path, "rb") as f:
                done[k] = pickle.load(f)
    log(f"{len(frames)} frame(s) in {len(shards)} shard(s): {len(done)} done, {len(shards) - len(done)} to compute "
        f"on {args.workers} worker(s)")
    if len(done) < len(shards):
        ray = _start(args)
        cls = _actor(ray, _EvalWorker)
        pool = [cls.remote(args.model, opts, dataset, protocols) for _ in range(args.workers)]

        def record(result):
            k, accs = result
            tmp = os.path.join(state, f"shard_{k:06d}.tmp")
            with open(tmp, "wb") as f:
                pickle.dump(accs, f)
            os.replace(tmp, os.path.join(state, f"shard_{k:06d}.pkl"))  # a finished shard, never a partial one
            done[k] = accs
        _run(ray, pool, [("eval", (k, s)) for k, s in enumerate(shards) if k not in done], record)
    stem = os.path.splitext(os.path.basename(args.model))[0]
    label = args.size or m.info["label"]
    runs = []
    for p, protocol in enumerate(protocols):
        total = pixood.metrics.PixelAccumulator()
        for k in range(len(shards)):
            total.merge(done[k][p])
        metrics = total.metrics("exact")
        metrics.pop("compat")
        # As report.json writes undefined metrics (no positives, one class only): null.
        metrics = {k: None if isinstance(v, float) and v != v else v for k, v in metrics.items()}
        runs.append({"id": f"{stem}-s{label}-{args.scoring}" if args.size else f"{stem}-{args.scoring}",
                     "protocol": protocol, "frames": total.frames, "metrics": {"exact": metrics},
                     **{k: metrics[k] for k in ("ap", "fpr95", "auroc")}})
    report = {"tool": "pixood.ray eval", "dataset": dataset, "subset": ds.subset, "runs": runs,
              "settings": {"options": opts, "workers": args.workers, "shard": args.batch}}
    with open(os.path.join(args.out, "report.json"), "w") as f:
        json.dump(report, f, indent=1)
    return report
