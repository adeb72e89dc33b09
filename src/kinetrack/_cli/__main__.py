from kinetrack._cli import main

main()
