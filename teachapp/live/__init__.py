"""Live topics of a running ``teachapp serve``: one encoder, several live sinks.

:mod:`teachapp.live.tap` holds the contract between the session and a transport
(:class:`LiveChannel`, :class:`LiveSample`, :class:`LiveTransport`) and the tap that feeds them
(:class:`LiveTap`); :mod:`teachapp.live.encoder` turns ticks, events and waypoints into the bytes
a recording holds for them (:class:`LiveEncoder`); :mod:`teachapp.live.zenoh_transport`
publishes them the way ROS 2's rmw_zenoh does (its conventions in :mod:`teachapp.live.rmw_zenoh`,
the type hashes in :mod:`teachapp.live.type_hash`).
"""
