from aeromanip.cli.main import main

raise SystemExit(main())
