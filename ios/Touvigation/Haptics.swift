// `haptic` requests (docs/bridge.md): tick, success, warning.

import UIKit

final class Haptics {
    private let tick = UIImpactFeedbackGenerator(style: .light)
    private let notification = UINotificationFeedbackGenerator()

    init() {
        // Warmed up so the first cue is not late (the Taptic Engine sleeps when idle).
        tick.prepare()
        notification.prepare()
    }

    func play(_ pattern: HapticPattern) {
        switch pattern {
        case .tick:
            tick.impactOccurred()
            tick.prepare()
        case .success:
            notification.notificationOccurred(.success)
            notification.prepare()
        case .warning:
            notification.notificationOccurred(.warning)
            notification.prepare()
        }
    }
}
