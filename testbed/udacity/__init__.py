"""The Udacity-simulator bridge: guard an ADS in the simulator SelfOracle and ThirdEye drive.

``deepguard serve udacity --ads DIR --monitor DIR --spec SPEC`` is a Socket.IO server on
127.0.0.1 speaking the simulator's protocol (Engine.IO revision 3, python-socketio 4.x;
the ``udacity`` extra): per ``telemetry`` frame the ADS computes O, the monitor gives the
verdict, the enforcer edits O into O′, and O′ goes back as the ``steer`` event. Importing this
package is light; the modules load what they need:

* :mod:`.protocol` — telemetry parsing and reply building (pure functions, never raise)
* :mod:`.driver` — DAVE-2 / Epoch / Chauffeur trained on a ``driving_log.csv`` recording
  (:func:`~.driver.train_udacity`) and the driver that steers with it
* :mod:`.bridge` — :class:`~.bridge.UdacityBridge`: ADS → monitor → enforcer per telemetry,
  audit log and run CSV, without sockets
* :mod:`.server` — :class:`~.server.UdacityServer`: the Socket.IO server (eventlet)
* :mod:`.replay` — the simulator without Unity: a client of its protocol replaying frames
* :mod:`.synthetic` — generated 320×160 recordings for trying it all out
* :mod:`.cli` — ``serve udacity``, ``train-udacity``, ``replay-udacity``

See ``docs/udacity.md``.

>>> from deepguard.testbed.udacity.protocol import FRAME_SHAPE
>>> FRAME_SHAPE
(160, 320, 3)
"""
