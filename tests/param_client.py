"""A node's parameter services as ``ros2 param`` calls them (rcl_interfaces ListParameters,
DescribeParameters, GetParameters, SetParameters on /<node>/...), for the cross-package tests."""
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.parameter import Parameter, parameter_value_to_python


class ParameterClient:
    """The parameter services of node ``target`` (a name like 'model_node'), called from ``node``
    spun by ``executor`` (which may spin the target too)."""

    def __init__(self, node, executor, target: str):
        self.node, self.executor, self.target = node, executor, target

    def _call(self, srv, service, request):
        cli = self.node.create_client(srv, f"/{self.target}/{service}")
        try:
            assert cli.wait_for_service(timeout_sec=10), f"/{self.target}/{service} not available"
            fut = cli.call_async(request)
            self.executor.spin_until_future_complete(fut, timeout_sec=10)
            assert fut.done(), f"/{self.target}/{service}: no answer"
            return fut.result()
        finally:
            self.node.destroy_client(cli)

    def names(self) -> list[str]:
        return list(self._call(ListParameters, "list_parameters", ListParameters.Request()).result.names)

    def describe(self, names):
        return {d.name: d for d in self._call(DescribeParameters, "describe_parameters",
                                              DescribeParameters.Request(names=list(names))).descriptors}

    def get(self, name):
        v = self._call(GetParameters, "get_parameters", GetParameters.Request(names=[name])).values[0]
        return parameter_value_to_python(v)

    def set(self, name, value):
        """(successful, reason) of SetParameters for one parameter."""
        r = self._call(SetParameters, "set_parameters",
                       SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]))
        return r.results[0].successful, r.results[0].reason
