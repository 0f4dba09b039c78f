from penpuppet.cli import main

raise SystemExit(main())
