# SPDX-License-Identifier: Apache-2.0
"""Files in and out.

* :mod:`.measured`: measured runs and displacement records (CSV/MAT), and the run CSV writer;
* :mod:`.rpc3`: MTS RPC III time histories (dyno and rig drive files);
* :mod:`.fvc_csv`: force-velocity tables as CSV;
* :mod:`.toml`: the TOML writer for definition files.
"""
