"""Readers and writers of the real dataset formats (formats.md), and the window they produce.

* :mod:`~radar_pyg.io.radarscenes` (with :mod:`~radar_pyg.io.radarscenes_layout`, the
  dataset folder, :mod:`~radar_pyg.io.radarscenes_sequence`, a sequence's
  ``radar_data.h5`` and ``scenes.json``, and :mod:`~radar_pyg.io.odometry`, the ego pose
  of a scan): the RadarScenes reader, sequences cut into ego-motion-compensated windows;
* :mod:`~radar_pyg.io.radarscenes_writer`: writes the RadarScenes layout (the simulator,
  :mod:`radar_pyg.sim`, and the test fixtures use it);
* :mod:`~radar_pyg.io.nuscenes` (with :mod:`~radar_pyg.io.nuscenes_root`, the dataroot
  opened by the devkit and its official splits, :mod:`~radar_pyg.io.nuscenes_pcd`, the radar
  ``.pcd`` files, and :mod:`~radar_pyg.io.nuscenes_boxes`, the annotation boxes as arrays):
  the nuScenes reader, one ego-motion-compensated window per key frame;
* :mod:`~radar_pyg.io.nuscenes_writer`: writes a nuScenes dataroot (the simulator and the
  test fixtures use it);
* :mod:`~radar_pyg.io.window`: :class:`~radar_pyg.io.window.RadarWindow` (reader output)
  and its conversion to a PyG ``Data``;
* :mod:`~radar_pyg.io.errors`: :class:`~radar_pyg.io.errors.DatasetFormatError`, the
  one-line error for a bad file.
"""
