"""A bag written and read back by an independent reader: every field of the layout and the log times.

Issue 16: writing each stride equal to its size passed every bag test (the 2-D weights' strides were never
read back). Here rosbags' AnyReader, not our reader, decodes what BagWriter wrote.
"""

import numpy as np
from rosbags.highlevel import AnyReader

from ddpc_common import contract
from ddpc_experiment.bags.bag import BagWriter

START = 1_700_000_000_000_000_000


def test_weights_levels_and_log_times_read_back_exactly(tmp_path):
    weights = np.arange(78.0).reshape(3, 26) / 7.0
    bag = BagWriter(tmp_path / "bag", "/tank1", "", start_ns=START)
    for sample in range(3):
        time_s = 5.0 * sample
        bag.write("weights", *contract.encode(contract.WEIGHTS, sample, time_s, weights + sample), time_s)
        bag.write("levels", *contract.encode(contract.LEVELS, sample, time_s, [0.1, 0.2, 0.3 + sample]), time_s)
    bag.close()
    with AnyReader([tmp_path / "bag"]) as reader:
        rows = [(connection.topic, timestamp, reader.deserialize(raw, connection.msgtype))
                for connection, timestamp, raw in reader.messages()]
    weights_rows = [(t, m) for topic, t, m in rows if topic == "/tank1/weights"]
    assert [t for t, _ in weights_rows] == [START, START + 5_000_000_000, START + 10_000_000_000]
    for sample, (_, message) in enumerate(weights_rows):
        dims = [(d.label, d.size, d.stride) for d in message.layout.dim]
        # header dimension, then r x n row-major: stride of a dimension = the product of the sizes from it on
        assert dims == [("output", 3, 78), ("regressor", 26, 26)], dims
        assert message.layout.data_offset == contract.HEADER
        assert message.data[:2].tolist() == [sample, 5.0 * sample]  # sample index and time, seconds
        np.testing.assert_array_equal(message.data[2:].reshape(3, 26), weights + sample)
    levels = [m for topic, _, m in rows if topic == "/tank1/levels"]
    assert [(d.label, d.size, d.stride) for d in levels[2].layout.dim] == [("tank", 3, 3)]
    assert levels[2].data.tolist() == [2.0, 10.0, 0.1, 0.2, 2.3]
