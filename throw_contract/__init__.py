"""The EvaluatePolicy contract: what a server of policy returns (a simulator, a robot)
and its clients (a learner, a tool) agree on, written once.

- `names`: the service's and the throw topics' names, their QoS profiles' names, and the
  parameters a server's node declares;
- `evaluate`: a request and an answer as Python (pack, unpack, each one's checks, the
  probe rule, splitting a batch to a server's max_batch) and the model fingerprint;
- `client`: one server's client, its answers checked against the contract;
- `check`: `throw_check SERVICE`, which checks anyone's server against every rule.

docs/contract.md states each rule with the test that checks it.
"""
