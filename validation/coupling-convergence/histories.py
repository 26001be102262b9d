"""Print the coupling's residual history of the first steps of a run: python3 histories.py RUN.mcap [STEPS]."""
import json
import sys

from mcap.reader import make_reader

with open(sys.argv[1], "rb") as f:
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    for n, (_, _, msg) in enumerate(make_reader(f).iter_messages(topics=["/coupling"])):
        if n >= steps:
            break
        d = json.loads(msg.data)
        print(d["step"], d["iterations"], " ".join("%.2e" % x for x in d["residuals"]))
