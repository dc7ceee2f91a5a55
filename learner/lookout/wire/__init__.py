"""The wire layer: the lookout protocol of ``proto/`` in Python, with no I/O.

- :mod:`lookout.wire.messages`: the messages as dataclasses (the Rust structs, field for field);
- :mod:`lookout.wire.codec`: their bytes (encode what the learner sends, decode what it
  receives; total on hostile input);
- :mod:`lookout.wire.keyexpr`: every Zenoh key expression, as a function;
- :mod:`lookout.wire.errors`: every exception the learner raises.

Nothing here imports Zenoh, the client (:mod:`lookout.client`) or the commands
(:mod:`lookout.commands`).
"""
