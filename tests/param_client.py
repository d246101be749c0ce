"""A node's parameter services as ``ros2 param`` calls them (rcl_interfaces ListParameters,
DescribeParameters, GetParameters, SetParameters on /<node>/...), for the cross-package tests."""
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.parameter import Parameter, parameter_value_to_python


ANSWER_S = 10.0   # how long a call may go unanswered in all
ATTEMPT_S = 2.0   # one request's wait before it is sent again


class ParameterClient:
    """The parameter services of node ``target`` (a name like 'model_node'), called from ``node``
    spun by ``executor`` (which may spin the target too).

    A parameter request unanswered after ATTEMPT_S is sent again: a server's response writer that
    has not yet matched a new client's response reader drops the answer after 100 ms ("failed to
    send response (timeout)": rmw_fastrtps' service discovery race, ros2/ros2#1253,
    ros2/rmw_fastrtps#704), though wait_for_service saw the server (seen in CI on 2026-12-24:
    /module_emulator/list_parameters unanswered for 10 s). Lists, descriptions and gets are
    idempotent; a set sent twice sets the same value twice (an emulator's ``inject`` would inject
    its fault twice). Other services (``_call`` with ``again=False``: a lifecycle transition) are
    asked once."""

    def __init__(self, node, executor, target: str):
        self.node, self.executor, self.target = node, executor, target

    def _call(self, srv, service, request, again: bool = False):
        cli = self.node.create_client(srv, f"/{self.target}/{service}")
        try:
            assert cli.wait_for_service(timeout_sec=ANSWER_S), f"/{self.target}/{service} not available"
            for _ in range(int(ANSWER_S / ATTEMPT_S) if again else 1):
                fut = cli.call_async(request)
                self.executor.spin_until_future_complete(fut, timeout_sec=ATTEMPT_S if again else ANSWER_S)
                if fut.done():
                    return fut.result()
                cli.remove_pending_request(fut)
            raise AssertionError(f"/{self.target}/{service}: no answer in {ANSWER_S:g} s")
        finally:
            self.node.destroy_client(cli)

    def names(self) -> list[str]:
        return list(self._call(ListParameters, "list_parameters", ListParameters.Request(), again=True).result.names)

    def describe(self, names):
        return {d.name: d for d in self._call(DescribeParameters, "describe_parameters",
                                              DescribeParameters.Request(names=list(names)), again=True).descriptors}

    def get(self, name):
        v = self._call(GetParameters, "get_parameters", GetParameters.Request(names=[name]), again=True).values[0]
        return parameter_value_to_python(v)

    def set(self, name, value):
        """(successful, reason) of SetParameters for one parameter."""
        r = self._call(SetParameters, "set_parameters",
                       SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]), again=True)
        return r.results[0].successful, r.results[0].reason
