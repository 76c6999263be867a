"""Nodes over zenoh: one node per process (or thread, or machine), wired by zenoh pub/sub.

What every member agrees on, and how it finds the others:

- `config`: the one safe-by-default zenoh configuration (loopback only, no scouting)
- `keys`: the key scheme of a session (signals, health, control) and its small messages
- `plan`: what every member agrees on (windows, producers, consumers, the session hash)
- `sessions`: session files, so `tap` and `status` find a local session without scouting

A member of a session (`participant` composes these parts):

- `journal`: what a member says and remembers
- `checks`: rejections of bad messages, the frame check
- `event_loop` (and its `alarm`): the inbox, the frame channels, timers, `wait_until`
- `connection`: the member's zenoh session and what it declares there
- `membership`: who is in the session and how each is (liveliness, lost members, refusals)
- `control`: progress (credits), events, stop and start
- `barrier`: waiting for the others before the run, lingering after it

The members and the tools:

- `ports`: a member's ends of the signals (inputs received, a node's outputs)
- `node_runner`: one node: kernel + subscribers + publishers, joined by sample index
- `collector`: the launcher's member: collects, records and assembles the results
- `launcher`: `rehabflow run` over zenoh: spawns the nodes and watches them
- `observe`: `rehabflow status`, `rehabflow tap`, `rehabflow router`
- `tuning`: a node's side of live tuning (`rehabflow set` / `get`), and the sample a change takes
- `tuning_client`: `rehabflow set` and `rehabflow get` as library calls

README.md, section "Nodes over zenoh", describes the design for users.
"""
