if __name__ == "__main__":
    # the script imports `hev_contract`: run that module's main, so that its
    # Unit is the one the script derives from
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import hev_contract

    sys.exit(hev_contract.main())
