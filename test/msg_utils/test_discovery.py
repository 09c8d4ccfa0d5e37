"""Who sees the whole graph behind a discovery server, and the server's process
(msg_utils/discovery.py)."""
from msg_utils.discovery import SERVER_VARIABLE, SUPER_CLIENT_VARIABLE, DiscoveryServer, see_the_whole_graph


def test_a_node_that_reads_the_graph_is_a_super_client_only_behind_a_server():
    alone = {}
    see_the_whole_graph(alone)
    assert SUPER_CLIENT_VARIABLE not in alone
    behind = {SERVER_VARIABLE: '127.0.0.1:11811'}
    see_the_whole_graph(behind)
    assert behind[SUPER_CLIENT_VARIABLE] == 'TRUE'
    told = {SERVER_VARIABLE: '127.0.0.1:11811', SUPER_CLIENT_VARIABLE: 'FALSE'}
    see_the_whole_graph(told)
    assert told[SUPER_CLIENT_VARIABLE] == 'FALSE'  # the user's word stands


def test_the_server_runs_until_ended_and_a_bad_address_ends_it_at_once():
    server = DiscoveryServer('127.0.0.1')
    try:
        assert server.wait_started(0.5) and server.address.startswith('127.0.0.1:')
    finally:
        server.end()
    assert not server.running()
    bad = DiscoveryServer('999.1.1.1', port=11811)
    try:
        assert not bad.wait_started(3.0)
    finally:
        bad.end()
