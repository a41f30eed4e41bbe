from simuser.cli import main

raise SystemExit(main())
