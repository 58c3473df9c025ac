from iosg_cli.app import main

main()
