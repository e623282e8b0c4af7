"""``python -m ddhls_gym.cli``: the ``ddhls-gym`` command."""

import sys

from ddhls_gym.cli import main

sys.exit(main())
