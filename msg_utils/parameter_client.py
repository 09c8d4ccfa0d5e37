"""Another node's parameters, read over its parameter services."""
from __future__ import annotations

import time

from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.parameter import parameter_value_to_python

from msg_utils.answers import first_answer


class ParameterClient:
    """The parameter services of one node: which names it declares, and their values.

    rclpy answers a GetParameters request that names an undeclared parameter with no
    values at all, so a read of names a node may lack lists the declared ones first.
    Both requests are safe to send again, and are, until answered (msg_utils.answers).
    """

    def __init__(self, node, spinner, server: str):
        self.node = node
        self.spinner = spinner
        self.server = server
        self.lister = node.create_client(ListParameters, f'{server}/list_parameters')
        self.getter = node.create_client(GetParameters, f'{server}/get_parameters')

    def close(self) -> None:
        self.node.destroy_client(self.lister)
        self.node.destroy_client(self.getter)

    def list_request(self, _previous=None):
        """The future of the names the node declares."""
        return self.lister.call_async(ListParameters.Request())

    def get_request(self, names):
        """The future of the values of `names`, all declared."""
        return self.getter.call_async(GetParameters.Request(names=list(names)))

    def withdraw(self, future) -> None:
        self.lister.remove_pending_request(future)
        self.getter.remove_pending_request(future)

    @staticmethod
    def declared(names, listed) -> list[str]:
        """Those of `names` that a ListParameters answer holds."""
        have = set(listed.result.names)
        return [name for name in names if name in have]

    @staticmethod
    def values(names, asked, response) -> dict:
        """{name: value} of each of `names`: the values of a read of `asked`, and None for
        a name the node does not declare."""
        got = dict(zip(asked, (parameter_value_to_python(v) for v in response.values)))
        return {name: got.get(name) for name in names}

    def read(self, names, timeout: float) -> dict | None:
        """{name: value or None} of `names` (None if the node does not answer within
        timeout s)."""
        deadline = time.monotonic() + timeout

        def ask(send):
            return first_answer(send, self.spinner.spin, max(0.0, deadline - time.monotonic()),
                                withdraw=self.withdraw, poll=self.spinner.poll)

        listed = ask(self.list_request)
        if listed is None:
            return None
        asked = self.declared(names, listed)
        response = ask(lambda: self.get_request(asked))
        return None if response is None else self.values(names, asked, response)
