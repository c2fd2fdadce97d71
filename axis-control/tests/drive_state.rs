//! The CiA 402 drive state machine against the standard's tables written out by hand
//! (CiA 402-2 Table 27 command coding, the statusword state coding, the state diagram's
//! transitions), checked over all 65 536 controlwords and statuswords in every state.
#![allow(clippy::unwrap_used)]

use axis_control::{
    Controlword, DriveCommand as C, DriveState as S, DriveStateMachine, QuickStopOption,
    QuickStopOptionError, StatusFlags, Statusword, StopRamp, Transition,
};
use std::sync::OnceLock;

/// Parses a bit pattern: `text` gives the bits named in `bits` (most significant first), each
/// '0', '1' or 'x' (either). Returns (mask, value).
fn pattern(bits: &[u8], text: &str) -> (u16, u16) {
    assert_eq!(bits.len(), text.len(), "{text}");
    let mut mask = 0;
    let mut value = 0;
    for (&bit, c) in bits.iter().zip(text.chars()) {
        match c {
            '0' => mask |= 1 << bit,
            '1' => {
                mask |= 1 << bit;
                value |= 1 << bit;
            }
            'x' => {}
            _ => panic!("bad pattern {text}"),
        }
    }
    (mask, value)
}

/// CiA 402-2 Table 27 (command coding), columns bit 7, 3, 2, 1, 0 copied from the standard;
/// 'x' is the table's don't-care. Fault reset's "0 → 1" is written as its level 1 here (the
/// edge is tested on the state machine).
const COMMAND_CODING: [(C, &str); 8] = [
    (C::Shutdown, "0x110"),
    (C::SwitchOn, "00111"),
    (C::SwitchOnAndEnable, "01111"),
    (C::DisableVoltage, "0xx0x"),
    (C::QuickStop, "0x01x"),
    (C::DisableOperation, "00111"),
    (C::EnableOperation, "01111"),
    (C::FaultReset, "1xxxx"),
];

/// The command the table gives for `cw` in `state`: the one row that matches, where the two
/// pairs of rows that share a code are told apart by the state (Disable operation is the name
/// of 0111 where operation is enabled, i.e. Operation enabled and Quick stop active; Enable
/// operation the name of 1111 where it leads to or stays in Operation enabled by transition 4
/// or 16: Switched on, Operation enabled, Quick stop active).
fn table_command(cw: u16, state: S) -> C {
    static CODING: OnceLock<Vec<(C, (u16, u16))>> = OnceLock::new();
    let coding = CODING.get_or_init(|| {
        COMMAND_CODING
            .iter()
            .map(|(c, text)| (*c, pattern(&[7, 3, 2, 1, 0], text)))
            .collect()
    });
    let operating = matches!(state, S::OperationEnabled | S::QuickStopActive);
    let enabling = operating || state == S::SwitchedOn;
    let mut rows = coding.iter().filter(|(c, (mask, value))| {
        let named_here = match c {
            C::SwitchOn => !operating,
            C::DisableOperation => operating,
            C::SwitchOnAndEnable => !enabling,
            C::EnableOperation => enabling,
            _ => true,
        };
        cw & mask == *value && named_here
    });
    let first = rows.next().map(|(c, _)| *c);
    let second = rows.next().map(|(c, _)| *c);
    match (first, second) {
        (Some(c), None) => c,
        _ => panic!("cw {cw:#06x} in {state}: rows {first:?}, {second:?}"),
    }
}

#[test]
fn every_controlword_decodes_to_the_command_of_table_27_in_every_state() {
    for state in S::ALL {
        let mut counts = [0usize; 8];
        for cw in 0..=u16::MAX {
            let want = table_command(cw, state);
            assert_eq!(Controlword(cw).command(state), want, "{cw:#06x} in {state}");
            counts[want as usize] += 1;
        }
        // Exact counts: a row with n fixed bits codes 2^(16 - n) words; bit 7 = 1 is half of
        // them (32768); with bit 7 = 0, Disable voltage fixes 2 bits (16384), Quick stop 3
        // (8192), Shutdown 4 (4096), and the two 0111 / 1111 codes 5 each (2048).
        let want = match state {
            S::OperationEnabled | S::QuickStopActive => {
                [4096, 0, 0, 16384, 8192, 2048, 2048, 32768]
            }
            S::SwitchedOn => [4096, 2048, 0, 16384, 8192, 0, 2048, 32768],
            _ => [4096, 2048, 2048, 16384, 8192, 0, 0, 32768],
        };
        assert_eq!(counts, want, "{state}");
    }
}

#[test]
fn the_canonical_controlwords_decode_as_the_manuals_write_them() {
    // The example values of the table: 0x0006 Shutdown, 0x0007 Switch on, 0x000F Enable
    // operation, 0x0000 Disable voltage, 0x0002 Quick stop, 0x0080 Fault reset.
    let cases = [
        (0x0006, S::SwitchOnDisabled, C::Shutdown),
        (0x0007, S::ReadyToSwitchOn, C::SwitchOn),
        (0x000F, S::ReadyToSwitchOn, C::SwitchOnAndEnable),
        (0x000F, S::SwitchedOn, C::EnableOperation),
        (0x0007, S::OperationEnabled, C::DisableOperation),
        (0x0000, S::OperationEnabled, C::DisableVoltage),
        (0x0002, S::OperationEnabled, C::QuickStop),
        (0x0080, S::Fault, C::FaultReset),
        // High bits (halt, mode specific, manufacturer) are not command bits.
        (0xFF76, S::SwitchOnDisabled, C::Shutdown),
        (0x0101, S::SwitchedOn, C::DisableVoltage),
    ];
    for (cw, state, want) in cases {
        assert_eq!(Controlword(cw).command(state), want, "{cw:#06x} in {state}");
    }
    // The word each command is written as: the first eight rows' values, which decode back to
    // the command in its state.
    for (cw, state, command) in &cases[..8] {
        assert_eq!(command.word(), Controlword(*cw), "{command:?}");
        assert_eq!(command.word().command(*state), *command);
    }
}

#[test]
fn controlword_fields_read_their_own_bits() {
    // One bit set at a time: (bit, switch on, enable voltage, quick stop requested, enable
    // operation, fault reset, halt, mode specific, manufacturer), from the bit layout table.
    let zero = Controlword(0);
    assert_eq!(
        (
            zero.switch_on(),
            zero.enable_voltage(),
            zero.quick_stop_requested()
        ),
        (false, false, true)
    );
    assert_eq!(
        (zero.enable_operation(), zero.fault_reset(), zero.halt()),
        (false, false, false)
    );
    assert_eq!((zero.mode_specific(), zero.manufacturer()), (0, 0));
    for bit in 0..16u16 {
        let cw = Controlword(1 << bit);
        assert_eq!(cw.bits(), 1 << bit);
        assert_eq!(cw.switch_on(), bit == 0, "bit {bit}");
        assert_eq!(cw.enable_voltage(), bit == 1, "bit {bit}");
        assert_eq!(cw.quick_stop_requested(), bit != 2, "bit {bit}");
        assert_eq!(cw.enable_operation(), bit == 3, "bit {bit}");
        assert_eq!(cw.fault_reset(), bit == 7, "bit {bit}");
        assert_eq!(cw.halt(), bit == 8, "bit {bit}");
        let mode = if matches!(bit, 4..=6 | 9) {
            1 << bit
        } else {
            0
        };
        assert_eq!(cw.mode_specific(), mode, "bit {bit}");
        let manufacturer = if bit >= 11 { 1 << (bit - 11) } else { 0 };
        assert_eq!(cw.manufacturer(), manufacturer, "bit {bit}");
    }
    assert_eq!(Controlword(0xF800).manufacturer(), 31);
    assert_eq!(Controlword::RESERVED, 0x0400);
}

/// The statusword state coding of the standard, bits 6 5 4 3 2 1 0 copied from its table
/// ('x' either value).
const STATE_CODING: [(S, &str); 8] = [
    (S::NotReadyToSwitchOn, "0xx0000"),
    (S::SwitchOnDisabled, "1xx0000"),
    (S::ReadyToSwitchOn, "01x0001"),
    (S::SwitchedOn, "01x0011"),
    (S::OperationEnabled, "01x0111"),
    (S::QuickStopActive, "00x0111"),
    (S::FaultReactionActive, "0xx1111"),
    (S::Fault, "0xx1000"),
];

#[test]
fn every_statusword_decodes_to_the_state_of_the_state_coding_table() {
    let patterns: Vec<(S, (u16, u16))> = STATE_CODING
        .iter()
        .map(|(s, text)| (*s, pattern(&[6, 5, 4, 3, 2, 1, 0], text)))
        .collect();
    let mut counts = [0usize; 8];
    let mut none = 0;
    for sw in 0..=u16::MAX {
        let matching: Vec<S> = patterns
            .iter()
            .filter(|(_, (mask, value))| sw & mask == *value)
            .map(|(s, _)| *s)
            .collect();
        assert!(matching.len() <= 1, "{sw:#06x}: {matching:?}");
        assert_eq!(
            Statusword(sw).state(),
            matching.first().copied(),
            "{sw:#06x}"
        );
        match matching.first() {
            Some(s) => counts[*s as usize] += 1,
            None => none += 1,
        }
    }
    // A pattern with n fixed bits matches 2^(16 - n) words: 5 fixed bits 2048, 6 fixed 1024.
    assert_eq!(counts, [2048, 2048, 1024, 1024, 1024, 1024, 2048, 2048]);
    assert_eq!(none, 65536 - 12288);
    for (state, (mask, value)) in patterns {
        assert_eq!(Statusword::pattern(state), (mask, value), "{state}");
    }
}

/// python-canopen's table, copied as data from canopen/profiles/p402.py (State402.SW_MASK):
/// state name, mask, value.
const CANOPEN_SW_MASK: [(&str, u16, u16); 8] = [
    ("NOT READY TO SWITCH ON", 0x4F, 0x00),
    ("SWITCH ON DISABLED", 0x4F, 0x40),
    ("READY TO SWITCH ON", 0x6F, 0x21),
    ("SWITCHED ON", 0x6F, 0x23),
    ("OPERATION ENABLED", 0x6F, 0x27),
    ("FAULT", 0x4F, 0x08),
    ("FAULT REACTION ACTIVE", 0x4F, 0x0F),
    ("QUICK STOP ACTIVE", 0x6F, 0x07),
];

/// The state python-canopen reads from `sw`, as its `BaseNode402.state` does: the first entry
/// of SW_MASK that matches, else "UNKNOWN".
fn canopen_state(sw: u16) -> &'static str {
    CANOPEN_SW_MASK
        .iter()
        .find(|(_, mask, value)| sw & mask == *value)
        .map_or("UNKNOWN", |(name, _, _)| *name)
}

#[test]
fn our_patterns_are_python_canopens_sw_mask() {
    for (name, mask, value) in CANOPEN_SW_MASK {
        let state = S::ALL
            .into_iter()
            .find(|s| s.name().to_uppercase() == name)
            .unwrap();
        assert_eq!(Statusword::pattern(state), (mask, value), "{name}");
    }
    for sw in 0..=u16::MAX {
        let ours = Statusword(sw).state().map(|s| s.name().to_uppercase());
        assert_eq!(
            ours.as_deref().unwrap_or("UNKNOWN"),
            canopen_state(sw),
            "{sw:#06x}"
        );
    }
}

#[test]
fn names_and_display_read_as_the_standard_writes_them() {
    let names: Vec<String> = S::ALL.iter().map(|s| format!("{s}")).collect();
    assert_eq!(
        names,
        [
            "Not ready to switch on",
            "Switch on disabled",
            "Ready to switch on",
            "Switched on",
            "Operation enabled",
            "Quick stop active",
            "Fault reaction active",
            "Fault"
        ]
    );
    let mut m = in_state(S::ReadyToSwitchOn, QuickStopOption::default());
    assert_eq!(
        m.on_controlword(Controlword(0x0007)).to_string(),
        "transition 3 (Ready to switch on → Switched on)"
    );
    assert_eq!(
        m.on_controlword(Controlword(0x0007)).to_string(),
        "no transition"
    );
    let mut m = in_state(S::ReadyToSwitchOn, QuickStopOption::default());
    assert_eq!(
        m.on_controlword(Controlword(0x000F)).to_string(),
        "transitions 3, 4 (Ready to switch on → Switched on → Operation enabled)"
    );
}

/// A machine brought to `state` by the standard's own events: boot done, then the controlwords
/// of the enable walk (0x06 Shutdown, 0x07 Switch on, 0x0F Enable operation), 0x02 Quick stop,
/// or a fault in Operation enabled (so Fault reaction active ramps) and its reaction done.
fn in_state(state: S, option: QuickStopOption) -> DriveStateMachine {
    let mut m = DriveStateMachine::with_quick_stop_option(option);
    let (boot, words, fault, done): (bool, &[u16], bool, bool) = match state {
        S::NotReadyToSwitchOn => (false, &[], false, false),
        S::SwitchOnDisabled => (true, &[], false, false),
        S::ReadyToSwitchOn => (true, &[0x06], false, false),
        S::SwitchedOn => (true, &[0x06, 0x07], false, false),
        S::OperationEnabled => (true, &[0x06, 0x07, 0x0F], false, false),
        S::QuickStopActive => (true, &[0x06, 0x07, 0x0F, 0x02], false, false),
        S::FaultReactionActive => (true, &[0x06, 0x07, 0x0F], true, false),
        S::Fault => (true, &[0x06, 0x07, 0x0F], true, true),
    };
    if boot {
        m.boot_done();
    }
    for &w in words {
        m.on_controlword(Controlword(w));
    }
    if fault {
        m.fault(0x5000);
    }
    if done {
        m.fault_reaction_done();
    }
    assert_eq!(
        m.state(),
        state,
        "reaching {state} with option {}",
        option.code()
    );
    m
}

/// Every supported quick stop option.
fn options() -> [QuickStopOption; 5] {
    [0, 1, 2, 5, 6].map(|c| QuickStopOption::from_code(c).unwrap())
}

/// (from, command, quick stop option codes, transition numbers, to).
type DiagramRow = (S, C, &'static [i16], &'static [u8], S);

/// The state diagram's controlword transitions, copied from the standard's transition table:
/// (from, command, the quick stop option codes it applies with, transition numbers, to).
const DIAGRAM: [DiagramRow; 16] = [
    (
        S::SwitchOnDisabled,
        C::Shutdown,
        ALL_OPTIONS,
        &[2],
        S::ReadyToSwitchOn,
    ),
    (
        S::ReadyToSwitchOn,
        C::SwitchOn,
        ALL_OPTIONS,
        &[3],
        S::SwitchedOn,
    ),
    (
        S::ReadyToSwitchOn,
        C::SwitchOnAndEnable,
        ALL_OPTIONS,
        &[3, 4],
        S::OperationEnabled,
    ),
    (
        S::ReadyToSwitchOn,
        C::DisableVoltage,
        ALL_OPTIONS,
        &[7],
        S::SwitchOnDisabled,
    ),
    (
        S::ReadyToSwitchOn,
        C::QuickStop,
        ALL_OPTIONS,
        &[7],
        S::SwitchOnDisabled,
    ),
    (
        S::SwitchedOn,
        C::EnableOperation,
        ALL_OPTIONS,
        &[4],
        S::OperationEnabled,
    ),
    (
        S::SwitchedOn,
        C::Shutdown,
        ALL_OPTIONS,
        &[6],
        S::ReadyToSwitchOn,
    ),
    (
        S::SwitchedOn,
        C::DisableVoltage,
        ALL_OPTIONS,
        &[10],
        S::SwitchOnDisabled,
    ),
    (
        S::SwitchedOn,
        C::QuickStop,
        ALL_OPTIONS,
        &[10],
        S::SwitchOnDisabled,
    ),
    (
        S::OperationEnabled,
        C::DisableOperation,
        ALL_OPTIONS,
        &[5],
        S::SwitchedOn,
    ),
    (
        S::OperationEnabled,
        C::Shutdown,
        ALL_OPTIONS,
        &[8],
        S::ReadyToSwitchOn,
    ),
    (
        S::OperationEnabled,
        C::DisableVoltage,
        ALL_OPTIONS,
        &[9],
        S::SwitchOnDisabled,
    ),
    (
        S::OperationEnabled,
        C::QuickStop,
        &[1, 2, 5, 6],
        &[11],
        S::QuickStopActive,
    ),
    (
        S::QuickStopActive,
        C::EnableOperation,
        &[5, 6],
        &[16],
        S::OperationEnabled,
    ),
    (
        S::QuickStopActive,
        C::DisableVoltage,
        ALL_OPTIONS,
        &[12],
        S::SwitchOnDisabled,
    ),
    (
        S::Fault,
        C::FaultReset,
        ALL_OPTIONS,
        &[15],
        S::SwitchOnDisabled,
    ),
];

/// Option 0 has no ramp: its quick stop is 11 and 12 at once.
const QUICK_STOP_WITHOUT_RAMP: (S, C, &[u8], S) = (
    S::OperationEnabled,
    C::QuickStop,
    &[11, 12],
    S::SwitchOnDisabled,
);

const ALL_OPTIONS: &[i16] = &[0, 1, 2, 5, 6];

/// The numbers of a transition, checking that its steps join up from `from`.
fn numbers(t: Transition, from: S) -> Vec<u8> {
    match t {
        Transition::None => vec![],
        Transition::Taken(s) => {
            assert_eq!(s.from, from, "{t}");
            vec![s.number]
        }
        Transition::Chained(a, b) => {
            assert_eq!((a.from, a.to), (from, b.from), "{t}");
            vec![a.number, b.number]
        }
    }
}

/// The machines of every state each option can reach: the eight of [`in_state`], Fault
/// reaction active without a ramp (a fault in Switch on disabled), and for options 5 and 6
/// Quick stop active after its ramp.
fn every_state(option: QuickStopOption) -> Vec<DriveStateMachine> {
    let mut all: Vec<DriveStateMachine> = S::ALL
        .into_iter()
        .filter(|&s| s != S::QuickStopActive || option.code() != 0)
        .map(|s| in_state(s, option))
        .collect();
    let mut cold = in_state(S::SwitchOnDisabled, option);
    cold.fault(0x5000);
    all.push(cold);
    if option.stays_in_quick_stop() {
        let mut stopped = in_state(S::QuickStopActive, option);
        stopped.quick_stop_done();
        all.push(stopped);
    }
    all
}

#[test]
fn every_controlword_in_every_state_takes_exactly_the_diagrams_transition() {
    let mut taken = 0usize;
    for option in options() {
        for base in every_state(option) {
            let from = base.state();
            for cw in 0..=u16::MAX {
                let command = table_command(cw, from);
                let mut want = DIAGRAM
                    .iter()
                    .find(|(s, c, opts, _, _)| {
                        *s == from && *c == command && opts.contains(&option.code())
                    })
                    .map(|(_, _, _, n, to)| (n.to_vec(), *to));
                let (s0, c0, n0, to0) = QUICK_STOP_WITHOUT_RAMP;
                if option.code() == 0 && from == s0 && command == c0 {
                    want = Some((n0.to_vec(), to0));
                }
                let mut m = base.clone();
                let t = m.on_controlword(Controlword(cw));
                let got = numbers(t, from);
                match want {
                    None => {
                        assert_eq!(t, Transition::None, "{cw:#06x} in {from}");
                        assert_eq!(m.state(), from);
                        assert_eq!(m.output_enabled(), base.output_enabled());
                        assert_eq!(m.must_ramp(), base.must_ramp());
                    }
                    Some((n, to)) => {
                        taken += 1;
                        assert_eq!(got, n, "{cw:#06x} in {from}, option {}", option.code());
                        assert_eq!((t.to(), m.state()), (Some(to), to), "{cw:#06x} in {from}");
                        // Entering Quick stop active starts its ramp; every other state
                        // reached by a controlword has the output on only in Operation enabled.
                        let ramp = to == S::QuickStopActive;
                        assert_eq!(m.must_ramp(), ramp, "{cw:#06x} in {from}");
                        let on = ramp || to == S::OperationEnabled;
                        assert_eq!(m.output_enabled(), on, "{cw:#06x} in {from}");
                    }
                }
            }
        }
    }
    // Per option, the words that take a transition (counts from the command coding: Shutdown
    // 4096, Switch on 2048, Switch on + enable 2048, Disable voltage 16384, Quick stop 8192,
    // Disable operation 2048, Enable operation 2048, Fault reset 32768):
    // Switch on disabled 4096; Ready to switch on 2048 + 2048 + 16384 + 8192 = 28672; Switched
    // on 2048 + 4096 + 16384 + 8192 = 30720; Operation enabled 2048 + 4096 + 16384 + 8192 =
    // 30720; Fault 32768; Fault reaction active (two machines) and Not ready to switch on 0.
    // That is 126976; Quick stop active adds 16384 (options 1, 2) or 2048 + 16384 = 18432 for
    // each of its two machines (options 5, 6).
    let common = 126_976;
    assert_eq!(taken, common * 5 + 16_384 * 2 + 18_432 * 2 * 2);
}

#[test]
fn each_numbered_transition_from_its_source_state() {
    let q2 = QuickStopOption::default();
    let q6 = QuickStopOption::from_code(6).unwrap();
    // 0: power-up.
    let m = DriveStateMachine::new();
    assert_eq!(m.state(), S::NotReadyToSwitchOn);
    assert_eq!(
        (m.output_enabled(), m.must_ramp(), m.error_code()),
        (false, false, 0)
    );
    assert_eq!(m.quick_stop_option().code(), 2);
    assert_eq!(DriveStateMachine::default(), m);
    // 1: initialised, once.
    let mut m = DriveStateMachine::new();
    assert_eq!(numbers(m.boot_done(), S::NotReadyToSwitchOn), [1]);
    assert_eq!(m.state(), S::SwitchOnDisabled);
    assert_eq!(m.boot_done(), Transition::None);
    // 2–11 and 15, 16 by controlword: (from, option, word, numbers, to).
    let cases: [(S, QuickStopOption, u16, &[u8], S); 17] = [
        (S::SwitchOnDisabled, q2, 0x06, &[2], S::ReadyToSwitchOn),
        (S::ReadyToSwitchOn, q2, 0x07, &[3], S::SwitchedOn),
        (S::ReadyToSwitchOn, q2, 0x0F, &[3, 4], S::OperationEnabled),
        (S::SwitchedOn, q2, 0x0F, &[4], S::OperationEnabled),
        (S::OperationEnabled, q2, 0x07, &[5], S::SwitchedOn),
        (S::SwitchedOn, q2, 0x06, &[6], S::ReadyToSwitchOn),
        (S::ReadyToSwitchOn, q2, 0x00, &[7], S::SwitchOnDisabled),
        (S::ReadyToSwitchOn, q2, 0x02, &[7], S::SwitchOnDisabled),
        (S::OperationEnabled, q2, 0x06, &[8], S::ReadyToSwitchOn),
        (S::OperationEnabled, q2, 0x00, &[9], S::SwitchOnDisabled),
        (S::SwitchedOn, q2, 0x00, &[10], S::SwitchOnDisabled),
        (S::SwitchedOn, q2, 0x02, &[10], S::SwitchOnDisabled),
        (S::OperationEnabled, q2, 0x02, &[11], S::QuickStopActive),
        (S::QuickStopActive, q2, 0x00, &[12], S::SwitchOnDisabled),
        (S::QuickStopActive, q6, 0x00, &[12], S::SwitchOnDisabled),
        (S::Fault, q2, 0x80, &[15], S::SwitchOnDisabled),
        (S::QuickStopActive, q6, 0x0F, &[16], S::OperationEnabled),
    ];
    for (from, option, cw, n, to) in cases {
        let mut m = in_state(from, option);
        let t = m.on_controlword(Controlword(cw));
        assert_eq!(numbers(t, from), n, "{cw:#06x} in {from}");
        assert_eq!(m.state(), to, "{cw:#06x} in {from}");
    }
    // 12 when the ramp is done (options 1 and 2), and at once with option 0.
    for code in [1, 2] {
        let mut m = in_state(
            S::QuickStopActive,
            QuickStopOption::from_code(code).unwrap(),
        );
        assert_eq!(numbers(m.quick_stop_done(), S::QuickStopActive), [12]);
        assert_eq!(
            (m.state(), m.output_enabled()),
            (S::SwitchOnDisabled, false)
        );
    }
    let mut m = in_state(S::OperationEnabled, QuickStopOption::from_code(0).unwrap());
    assert_eq!(
        numbers(m.on_controlword(Controlword(0x02)), S::OperationEnabled),
        [11, 12]
    );
    assert_eq!(
        (m.state(), m.output_enabled()),
        (S::SwitchOnDisabled, false)
    );
    // 13 from every state but the two fault states; 14 when the reaction is done.
    for from in S::ALL {
        let mut m = in_state(from, q2);
        let t = m.fault(0x2310);
        if matches!(from, S::FaultReactionActive | S::Fault) {
            assert_eq!(t, Transition::None, "{from}");
            assert_eq!((m.state(), m.error_code()), (from, 0x5000), "{from}");
        } else {
            assert_eq!(numbers(t, from), [13], "{from}");
            assert_eq!(
                (m.state(), m.error_code()),
                (S::FaultReactionActive, 0x2310)
            );
        }
    }
    let mut m = in_state(S::FaultReactionActive, q2);
    assert_eq!(
        numbers(m.fault_reaction_done(), S::FaultReactionActive),
        [14]
    );
    assert_eq!((m.state(), m.output_enabled()), (S::Fault, false));
}

#[test]
fn the_events_of_the_node_do_nothing_outside_their_state() {
    for option in options() {
        for base in every_state(option) {
            let from = base.state();
            let mut m = base.clone();
            if from != S::NotReadyToSwitchOn {
                assert_eq!(m.boot_done(), Transition::None, "{from}");
            }
            if from != S::FaultReactionActive {
                assert_eq!(m.fault_reaction_done(), Transition::None, "{from}");
            }
            let ramping_quick_stop = from == S::QuickStopActive && base.must_ramp();
            if !ramping_quick_stop {
                assert_eq!(m.quick_stop_done(), Transition::None, "{from}");
            }
            assert_eq!(m, base, "{from}");
        }
    }
}

#[test]
fn fault_reset_needs_a_rising_edge_of_bit_7() {
    let q2 = QuickStopOption::default();
    let mut m = in_state(S::Fault, q2);
    assert_eq!(m.error_code(), 0x5000);
    // The rising edge resets (15) and clears the error code.
    assert_eq!(numbers(m.on_controlword(Controlword(0x80)), S::Fault), [15]);
    assert_eq!((m.state(), m.error_code()), (S::SwitchOnDisabled, 0));
    // Bit 7 still held when the next fault has run its reaction: no second reset.
    m.fault(0x3210);
    m.fault_reaction_done();
    assert_eq!(m.on_controlword(Controlword(0x80)), Transition::None);
    assert_eq!(m.on_controlword(Controlword(0x8F)), Transition::None);
    assert_eq!((m.state(), m.error_code()), (S::Fault, 0x3210));
    // Released (no command in Fault), then raised again: the reset.
    assert_eq!(m.on_controlword(Controlword(0x00)), Transition::None);
    assert_eq!(numbers(m.on_controlword(Controlword(0x86)), S::Fault), [15]);
    // Bit 7 held from Switch on disabled on: Shutdown with bit 7 set is no command.
    assert_eq!(m.on_controlword(Controlword(0x86)), Transition::None);
    assert_eq!(m.state(), S::SwitchOnDisabled);
    // Raised during Fault reaction active, held into Fault: no reset.
    let mut m = in_state(S::FaultReactionActive, q2);
    assert_eq!(m.on_controlword(Controlword(0x80)), Transition::None);
    m.fault_reaction_done();
    assert_eq!(m.on_controlword(Controlword(0x80)), Transition::None);
    assert_eq!(m.state(), S::Fault);
    // A rising edge outside Fault is no reset either, and a machine that saw bit 7 rise in
    // Switch on disabled resets on the next edge only.
    let mut m = in_state(S::SwitchOnDisabled, q2);
    assert_eq!(m.on_controlword(Controlword(0x80)), Transition::None);
    m.fault(0x5000);
    m.fault_reaction_done();
    assert_eq!(m.on_controlword(Controlword(0x80)), Transition::None);
    assert_eq!(m.on_controlword(Controlword(0x00)), Transition::None);
    assert_eq!(numbers(m.on_controlword(Controlword(0x80)), S::Fault), [15]);
}

#[test]
fn a_fault_during_quick_stop_goes_to_fault_reaction_and_keeps_ramping() {
    for code in [1, 2, 5, 6] {
        let option = QuickStopOption::from_code(code).unwrap();
        let mut m = in_state(S::QuickStopActive, option);
        assert_eq!(numbers(m.fault(0x7121), S::QuickStopActive), [13]);
        assert_eq!(m.state(), S::FaultReactionActive);
        assert_eq!(
            (m.output_enabled(), m.must_ramp()),
            (true, true),
            "option {code}"
        );
        // Quick stop done means nothing here; the reaction's end does.
        assert_eq!(m.quick_stop_done(), Transition::None);
        assert_eq!(
            numbers(m.fault_reaction_done(), S::FaultReactionActive),
            [14]
        );
        assert_eq!((m.output_enabled(), m.must_ramp()), (false, false));
    }
    // Stopped in Quick stop active (option 5): the output is off, so the reaction has no ramp.
    let mut m = in_state(S::QuickStopActive, QuickStopOption::from_code(5).unwrap());
    m.quick_stop_done();
    m.fault(0x7121);
    assert_eq!(m.state(), S::FaultReactionActive);
    assert_eq!((m.output_enabled(), m.must_ramp()), (false, false));
}

#[test]
fn output_and_ramp_in_every_state() {
    let q2 = QuickStopOption::default();
    let q5 = QuickStopOption::from_code(5).unwrap();
    // (machine, output enabled, must ramp), by the choices in the module docs.
    let mut stopped = in_state(S::QuickStopActive, q5);
    assert_eq!(stopped.quick_stop_done(), Transition::None);
    let mut cold_fault = in_state(S::SwitchOnDisabled, q2);
    cold_fault.fault(0x5000);
    let mut resumed = stopped.clone();
    resumed.on_controlword(Controlword(0x0F));
    let cases = [
        (in_state(S::NotReadyToSwitchOn, q2), false, false),
        (in_state(S::SwitchOnDisabled, q2), false, false),
        (in_state(S::ReadyToSwitchOn, q2), false, false),
        (in_state(S::SwitchedOn, q2), false, false),
        (in_state(S::OperationEnabled, q2), true, false),
        (in_state(S::QuickStopActive, q2), true, true),
        (in_state(S::QuickStopActive, q5), true, true),
        (stopped.clone(), false, false),
        (resumed, true, false),
        (in_state(S::FaultReactionActive, q2), true, true),
        (cold_fault, false, false),
        (in_state(S::Fault, q2), false, false),
    ];
    for (m, output, ramp) in cases {
        assert_eq!((m.output_enabled(), m.must_ramp()), (output, ramp), "{m:?}");
    }
    // Stopped with option 5, the state is still Quick stop active and a second "done" is none.
    assert_eq!(stopped.state(), S::QuickStopActive);
    assert_eq!(stopped.quick_stop_done(), Transition::None);
    // Enable operation resumes while the ramp runs too (16), and ends the ramp.
    let mut m = in_state(S::QuickStopActive, q5);
    assert_eq!(
        numbers(m.on_controlword(Controlword(0x0F)), S::QuickStopActive),
        [16]
    );
    assert_eq!((m.output_enabled(), m.must_ramp()), (true, false));
    // With option 2 Enable operation does not resume: the ramp goes on.
    let mut m = in_state(S::QuickStopActive, q2);
    assert_eq!(m.on_controlword(Controlword(0x0F)), Transition::None);
    assert_eq!((m.state(), m.must_ramp()), (S::QuickStopActive, true));
}

#[test]
fn changing_the_option_during_quick_stop_changes_what_done_does() {
    let mut m = in_state(S::QuickStopActive, QuickStopOption::default());
    m.set_quick_stop_option(QuickStopOption::from_code(6).unwrap());
    assert_eq!(m.quick_stop_option().code(), 6);
    assert_eq!(m.quick_stop_done(), Transition::None);
    assert_eq!((m.state(), m.output_enabled()), (S::QuickStopActive, false));
    let mut m = in_state(S::QuickStopActive, QuickStopOption::from_code(6).unwrap());
    m.set_quick_stop_option(QuickStopOption::from_code(1).unwrap());
    assert_eq!(numbers(m.quick_stop_done(), S::QuickStopActive), [12]);
    // Stopped with option 6, then set to 2: no ramp runs, so "done" is no event; Disable
    // voltage (12) still leaves.
    let mut m = in_state(S::QuickStopActive, QuickStopOption::from_code(6).unwrap());
    m.quick_stop_done();
    m.set_quick_stop_option(QuickStopOption::default());
    assert_eq!(m.quick_stop_done(), Transition::None);
    assert_eq!(m.state(), S::QuickStopActive);
    assert_eq!(
        numbers(m.on_controlword(Controlword(0x00)), S::QuickStopActive),
        [12]
    );
}

#[test]
fn quick_stop_option_codes() {
    // 0x605A: 0, 1, 2, 5, 6 are supported; every other INTEGER16 is refused with its value.
    let mut accepted = vec![];
    for code in i16::MIN..=i16::MAX {
        match QuickStopOption::from_code(code) {
            Ok(o) => {
                assert_eq!(o.code(), code);
                assert_eq!(QuickStopOption::try_from(code), Ok(o));
                accepted.push(code);
            }
            Err(e) => {
                let want = QuickStopOptionError::Unsupported {
                    value: code,
                    supported: [0, 1, 2, 5, 6],
                };
                assert_eq!(e, want);
            }
        }
    }
    assert_eq!(accepted, [0, 1, 2, 5, 6]);
    assert_eq!(QuickStopOption::default().code(), 2);
    let e = QuickStopOption::from_code(3).unwrap_err();
    assert_eq!(
        e.to_string(),
        "quick stop option code (0x605A) = 3 is not supported; supported: [0, 1, 2, 5, 6]"
    );
    // Which ramp, and whether the state stays, by the option's definition.
    let want = [
        (0, None, false),
        (1, Some(StopRamp::SlowDown), false),
        (2, Some(StopRamp::QuickStop), false),
        (5, Some(StopRamp::SlowDown), true),
        (6, Some(StopRamp::QuickStop), true),
    ];
    for (code, ramp, stays) in want {
        let o = QuickStopOption::from_code(code).unwrap();
        assert_eq!((o.ramp(), o.stays_in_quick_stop()), (ramp, stays), "{code}");
    }
}

#[test]
fn statusword_by_hand_in_every_state() {
    // The state's value with bit 5 (0x20) set except in Quick stop active, no flags.
    let q5 = QuickStopOption::from_code(5).unwrap();
    let want = [
        (S::NotReadyToSwitchOn, 0x0020),
        (S::SwitchOnDisabled, 0x0060),
        (S::ReadyToSwitchOn, 0x0021),
        (S::SwitchedOn, 0x0023),
        (S::OperationEnabled, 0x0027),
        (S::QuickStopActive, 0x0007),
        (S::FaultReactionActive, 0x002F),
        (S::Fault, 0x0028),
    ];
    for (state, word) in want {
        let m = in_state(state, q5);
        let sw = m.statusword(StatusFlags::default());
        assert_eq!(sw, Statusword(word), "{state}");
        assert_eq!(
            sw.quick_stop_active(),
            state == S::QuickStopActive,
            "{state}"
        );
        assert_eq!(
            sw.fault(),
            matches!(state, S::FaultReactionActive | S::Fault)
        );
    }
    // Each flag alone on Operation enabled (0x0027), at its bit.
    let flag = |f: fn(&mut StatusFlags)| {
        let mut flags = StatusFlags::default();
        f(&mut flags);
        Statusword::compose(S::OperationEnabled, flags).bits()
    };
    assert_eq!(flag(|f| f.voltage_enabled = true), 0x0037);
    assert_eq!(flag(|f| f.warning = true), 0x00A7);
    assert_eq!(flag(|f| f.remote = true), 0x0227);
    assert_eq!(flag(|f| f.target_reached = true), 0x0427);
    assert_eq!(flag(|f| f.internal_limit_active = true), 0x0827);
    assert_eq!(flag(|f| f.mode_specific = 1), 0x1027);
    assert_eq!(flag(|f| f.mode_specific = 3), 0x3027);
    assert_eq!(flag(|f| f.mode_specific = 4), 0x0027);
    assert_eq!(flag(|f| f.mode_specific = 0xFF), 0x3027);
    assert_eq!(flag(|f| f.manufacturer = 1), 0x4027);
    assert_eq!(flag(|f| f.manufacturer = 3), 0xC027);
    assert_eq!(flag(|f| f.manufacturer = 4), 0x0027);
    assert_eq!(flag(|f| f.manufacturer = 0xFF), 0xC027);
    // All of them: 0x0027 + 0x10 + 0x80 + 0x200 + 0x400 + 0x800 + 0x3000 + 0xC000 = 0xFEB7.
    let all = StatusFlags {
        voltage_enabled: true,
        warning: true,
        remote: true,
        target_reached: true,
        internal_limit_active: true,
        mode_specific: 3,
        manufacturer: 3,
    };
    let sw = Statusword::compose(S::OperationEnabled, all);
    assert_eq!(sw.bits(), 0xFEB7);
    assert_eq!(
        (
            sw.voltage_enabled(),
            sw.warning(),
            sw.remote(),
            sw.target_reached()
        ),
        (true, true, true, true)
    );
    assert_eq!(
        (
            sw.internal_limit_active(),
            sw.mode_specific(),
            sw.manufacturer()
        ),
        (true, 3, 3)
    );
    let none = Statusword(0x0027);
    assert_eq!(
        (
            none.voltage_enabled(),
            none.warning(),
            none.remote(),
            none.target_reached()
        ),
        (false, false, false, false)
    );
    assert_eq!(
        (
            none.internal_limit_active(),
            none.mode_specific(),
            none.manufacturer()
        ),
        (false, 0, 0)
    );
    assert_eq!(
        (
            Statusword(0x1000).mode_specific(),
            Statusword(0x4000).manufacturer()
        ),
        (1, 1)
    );
}

#[test]
fn every_composed_statusword_decodes_back_to_its_state() {
    for state in S::ALL {
        for bits in 0..32u8 {
            for mode_specific in 0..4 {
                for manufacturer in 0..4 {
                    let flags = StatusFlags {
                        voltage_enabled: bits & 1 != 0,
                        warning: bits & 2 != 0,
                        remote: bits & 4 != 0,
                        target_reached: bits & 8 != 0,
                        internal_limit_active: bits & 16 != 0,
                        mode_specific,
                        manufacturer,
                    };
                    let sw = Statusword::compose(state, flags);
                    assert_eq!(sw.state(), Some(state), "{state} {flags:?}");
                    assert_eq!(canopen_state(sw.bits()), state.name().to_uppercase());
                }
            }
        }
    }
}

/// python-canopen's controlwords and transition table, copied as data from
/// canopen/profiles/p402.py (State402.CW_* and State402.TRANSITIONTABLE): (from, to, word).
const CANOPEN_TRANSITIONS: [(&str, &str, u16); 16] = [
    ("READY TO SWITCH ON", "SWITCH ON DISABLED", 0x0000),
    ("OPERATION ENABLED", "SWITCH ON DISABLED", 0x0000),
    ("SWITCHED ON", "SWITCH ON DISABLED", 0x0000),
    ("QUICK STOP ACTIVE", "SWITCH ON DISABLED", 0x0000),
    ("SWITCH ON DISABLED", "READY TO SWITCH ON", 0x0006),
    ("SWITCHED ON", "READY TO SWITCH ON", 0x0006),
    ("OPERATION ENABLED", "READY TO SWITCH ON", 0x0006),
    ("READY TO SWITCH ON", "SWITCHED ON", 0x0007),
    ("OPERATION ENABLED", "SWITCHED ON", 0x0007),
    ("SWITCHED ON", "OPERATION ENABLED", 0x000F),
    ("QUICK STOP ACTIVE", "OPERATION ENABLED", 0x000F),
    ("OPERATION ENABLED", "QUICK STOP ACTIVE", 0x0002),
    ("FAULT", "SWITCH ON DISABLED", 0x0080),
    // The automatic ones, listed there with 0x00.
    ("NOT READY TO SWITCH ON", "SWITCH ON DISABLED", 0x0000),
    ("START", "NOT READY TO SWITCH ON", 0x0000),
    ("FAULT REACTION ACTIVE", "FAULT", 0x0000),
];

/// python-canopen's State402.NEXTSTATE2ANY: the next state on the way from a state with no
/// direct transition to the target.
fn canopen_next_indirect(from: &str) -> &'static str {
    match from {
        "FAULT" | "NOT READY TO SWITCH ON" | "QUICK STOP ACTIVE" => "SWITCH ON DISABLED",
        "SWITCH ON DISABLED" => "READY TO SWITCH ON",
        "READY TO SWITCH ON" => "SWITCHED ON",
        "SWITCHED ON" => "OPERATION ENABLED",
        "FAULT REACTION ACTIVE" => "FAULT",
        _ => "NOT READY TO SWITCH ON",
    }
}

/// The walk of `BaseNode402.state = target`: read the state from the statusword, send the
/// direct transition's word if TRANSITIONTABLE has one, else the word to the next state of
/// NEXTSTATE2ANY; until the state reads `target`. Returns the words sent and the transition
/// numbers our machine took for them.
fn canopen_walk(m: &mut DriveStateMachine, target: &str) -> (Vec<u16>, Vec<Vec<u8>>) {
    let (mut words, mut taken) = (vec![], vec![]);
    for _ in 0..8 {
        let from = canopen_state(m.statusword(StatusFlags::default()).bits());
        if from == target {
            return (words, taken);
        }
        let direct = CANOPEN_TRANSITIONS
            .iter()
            .find(|(f, t, _)| *f == from && *t == target);
        let next = direct.map_or(canopen_next_indirect(from), |(_, t, _)| *t);
        let (_, _, word) = CANOPEN_TRANSITIONS
            .iter()
            .find(|(f, t, _)| *f == from && *t == next)
            .unwrap();
        words.push(*word);
        let state = m.state();
        taken.push(numbers(m.on_controlword(Controlword(*word)), state));
    }
    panic!("python-canopen's walk to {target} did not arrive: {words:x?}");
}

#[test]
fn python_canopens_walk_reaches_operation_enabled() {
    let mut m = in_state(S::SwitchOnDisabled, QuickStopOption::default());
    let (words, taken) = canopen_walk(&mut m, "OPERATION ENABLED");
    assert_eq!(words, [0x0006, 0x0007, 0x000F]);
    assert_eq!(taken, [vec![2], vec![3], vec![4]]);
    assert_eq!(m.state(), S::OperationEnabled);
    // reset_from_fault: Disable voltage (bit 7 low), then the walk: 0x80 is the rising edge.
    let mut m = in_state(S::Fault, QuickStopOption::default());
    assert_eq!(m.on_controlword(Controlword(0x0000)), Transition::None);
    let (words, taken) = canopen_walk(&mut m, "OPERATION ENABLED");
    assert_eq!(words, [0x0080, 0x0006, 0x0007, 0x000F]);
    assert_eq!(taken, [vec![15], vec![2], vec![3], vec![4]]);
    // From a quick stop that stays (option 6): its direct 0x0F is transition 16.
    let mut m = in_state(S::QuickStopActive, QuickStopOption::from_code(6).unwrap());
    m.quick_stop_done();
    let (words, taken) = canopen_walk(&mut m, "OPERATION ENABLED");
    assert_eq!((words, taken), (vec![0x000F], vec![vec![16]]));
    // And its quick stop, then back down to Switch on disabled (12 by Disable voltage).
    let mut m = in_state(S::OperationEnabled, QuickStopOption::default());
    assert_eq!(
        canopen_walk(&mut m, "QUICK STOP ACTIVE"),
        (vec![0x0002], vec![vec![11]])
    );
    assert_eq!(
        canopen_walk(&mut m, "SWITCH ON DISABLED"),
        (vec![0x0000], vec![vec![12]])
    );
}
