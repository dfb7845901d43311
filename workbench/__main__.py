from workbench.core.cli import main

raise SystemExit(main())
