"""Reading a run's TensorBoard events in tests: scalar tags, HParams, the dashboard's layout."""

from __future__ import annotations

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def _scalars(log_dir) -> dict[str, list[int]]:
    events = EventAccumulator(str(log_dir))
    events.Reload()
    return {tag: [e.step for e in events.Scalars(tag)] for tag in events.Tags()["scalars"]}


def _hparams(log_dir) -> tuple[dict, list[str]]:
    """The hparams of a TensorBoard run (name -> value) and the metric tags it declares."""
    from tensorboard.plugins.hparams import plugin_data_pb2

    events = EventAccumulator(str(log_dir))
    events.Reload()
    content = events.PluginTagToContent("hparams")
    data = {tag: plugin_data_pb2.HParamsPluginData.FromString(c) for tag, c in content.items()}
    start = data["_hparams_/session_start_info"].session_start_info.hparams
    params = {name: getattr(v, v.WhichOneof("kind")) for name, v in start.items()}
    metrics = [m.name.tag for m in data["_hparams_/experiment"].experiment.metric_infos]
    return params, metrics


def _shown_first(log_dir) -> list[str]:
    """The hparams TensorBoard's HPARAMS page shows when it opens: the first five after its
    sort (``differs`` first, then by name); each boolean hparam must be typed as one."""
    from tensorboard.plugins.hparams import api_pb2, plugin_data_pb2

    events = EventAccumulator(str(log_dir))
    events.Reload()
    content = events.PluginTagToContent("hparams")["_hparams_/experiment"]
    infos = plugin_data_pb2.HParamsPluginData.FromString(content).experiment.hparam_infos
    start = _hparams(log_dir)[0]
    for info in infos:
        if isinstance(start.get(info.name), bool):
            assert info.type == api_pb2.DATA_TYPE_BOOL, info.name
    return [i.name for i in sorted(infos, key=lambda i: (not i.differs, i.name))][:5]


def _layout(log_dir) -> dict[str, dict[str, list[str]]]:
    """The run's custom-scalars layout: category -> chart title -> its tag patterns."""
    from tensorboard.plugins.custom_scalar import layout_pb2

    events = EventAccumulator(str(log_dir))
    events.Reload()
    (event,) = events.Tensors("custom_scalars__config__")
    layout = layout_pb2.Layout.FromString(event.tensor_proto.string_val[0])
    return {
        c.title: {chart.title: list(chart.multiline.tag) for chart in c.chart}
        for c in layout.category
    }
